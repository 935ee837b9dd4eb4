"""The reproduction campaign and its report (issue 10): ``make reproduce-quick``, ``make reproduce``.

    python -m sedtrans.reproduce quick      # reproduce/quick/*.toml -> results/reproduce-quick, then the report
    python -m sedtrans.reproduce full       # reproduce/full/*.toml  -> results/reproduce, then the report
    python -m sedtrans.reproduce report     # REPRODUCTION.md and reproduce/figures/*.png from a store
    python -m sedtrans.reproduce report --reference none   # without the rows of the quick archive beside
    python -m sedtrans.reproduce archive full   # archive the finished sweeps of results/reproduce
                                                # into reproduce/store/full (committed)
    python -m sedtrans.reproduce quick --estimate   # only the estimated run time
    python -m sedtrans.reproduce timing     # the finished runs' engine time into the archive's timing.csv
    python -m sedtrans.reproduce diagnose   # the rows that differ, on each bed and leaving each run out
    python -m sedtrans.reproduce legacy     # the earlier report's table (REPRODUCTION.md at e8dc7d4) kept as
                                            # reproduce/store/legacy/e8dc7d4.csv, which the full report sets beside
    python -m sedtrans.reproduce coverage   # reproduce/coverage/*.toml -> results/reproduce-coverage, then
                                            # the coverage of the error bars (coverage.md, coverage.png)

A campaign is a folder of sweep files (each a normal ``sedtrans sweep`` TOML file;
the sweep's name is the file's stem: ``water``, ``air``, ``density-s<S>``,
``exchange``).  Running it prints the estimated total run time first, then runs
the sweeps into one store, several at once within the core budget, resumably (a
finished scene is skipped, an interrupted one resumes from its last segment, a
failure is recorded and the others go on: see :mod:`sedtrans.sweep`).  The report
is made from whatever the store holds (:func:`sedtrans.paper.headlines`): the
paper's value, ours with its error, the runs (box, averaging time, seeds) and a
verdict computed from the numbers; and the figures of :mod:`sedtrans.figures`.
Hand-written notes (why we differ) go in ``reproduce/notes/<campaign>.md``
(:func:`notes_path`), which the report of that campaign's store includes as it is.  A report of another store than the quick campaign's archive sets its
rows beside that archive's (:func:`compare_rows`): every verdict that moved between the
quick boxes and this store, with both verdicts.

The ``quick`` and ``full`` campaigns survive the end of a session through their
committed archive (:mod:`sedtrans.archive`, ``reproduce/store/<campaign>/``): each
sweep is archived as it finishes; a sweep whose archive is complete and of the same
spec is taken from it and not run (said when the campaign starts; one whose spec
differs runs again, and that is said too); and the report is made from the archive,
so that it is regenerated from a fresh clone.  The report is a function of its store
alone (no date, no checkout commit: the runs' commits come from the store), so the
same archive gives REPRODUCTION.md byte for byte, and its figures byte for byte on
one machine (a PNG's pixels depend on the matplotlib and FreeType builds).

Numerics (time step, frozen bed, target error, ...) come from the defaults of
:class:`sedtrans.numerics.Numerics` and :class:`sedtrans.scene.RunControl` unless a
sweep file sets them.
"""
from __future__ import annotations

import argparse
import dataclasses
import heapq
import math
import os
import re
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

import numpy as np
from scipy import stats

from . import analysis, archive, blocking, engine, figures, paper, sweep
from .paths import archive_dir, repo_root
from .results import git_commit, read_result, read_sweep
from .scene import MIN_TARGET_BLOCKS
from .slurm import GRAIN_STEP_SECONDS, SEGMENT_START_SECONDS, STEP_SECONDS

__all__ = ["CAMPAIGNS", "ARCHIVED", "BED_STRETCHES", "campaign_specs", "run_seconds", "estimate", "print_estimate",
           "taken_from_archive", "run_campaign", "cost_factors",
           "VERDICTS", "verdict_class", "compare_rows", "comparison_lines", "default_reference",
           "write_report", "coverage", "write_coverage", "pool_coverage", "plot_coverage", "COVERAGE_WINDOWS", "COVERAGE_REST",
           "COVERAGE_COLUMNS", "TIMING_COLUMNS", "run_timing", "write_timing", "timing_lines",
           "setup_lines", "notes_path", "relinked", "campaign_report_paths", "report_paths", "DIAGNOSIS_COLUMNS", "diagnose", "diagnosis_lines",
           "exchange_lag_lines", "hop_lines", "mu_ratio_lines", "LEGACY_COMMIT", "LEGACY_KEYS", "LEGACY_COLUMNS", "parse_report", "legacy_path",
           "write_legacy", "legacy_rows", "default_legacy", "legacy_lines", "main"]

#: The campaigns: name -> (folder of sweep files, store).  ``coverage``: long runs whose
#: windows test the error bars (:func:`coverage`).
CAMPAIGNS = {"quick": ("reproduce/quick", "results/reproduce-quick"), "full": ("reproduce/full", "results/reproduce"),
             "coverage": ("reproduce/coverage", "results/reproduce-coverage")}
#: The campaigns with a committed archive (sedtrans.paths.archive_dir): the coverage runs are
#: read for their time series, which an archive does not keep.
ARCHIVED = ("quick", "full")
#: Bed preparation in the estimate: stretches of settle_time (a poured 10 d bed comes to
#: rest in one or two, RunControl.settle_time).
BED_STRETCHES = 2


def campaign_specs(folder: Path) -> dict:
    """``{name: SweepSpec}`` of every ``*.toml`` in ``folder`` (name = file stem), sorted."""
    folder = Path(folder)
    files = sorted(folder.glob("*.toml"))
    if not files:
        raise ValueError(f"{folder}: no sweep files (*.toml)")
    return {f.stem: sweep.load_spec(f) for f in files}


def run_seconds(scene, control, done_time: float = 0.0) -> float:
    """Expected wall time of one run in s: the steps of the transient (``min_transient``),
    the steadiness test (:data:`MIN_TARGET_BLOCKS` blocks) and the averaging
    (``average_time``; with an error target, up to ``max_time``: the target stops a run
    only once its error has a plateau, :mod:`sedtrans.blocking`, which needs ~320
    correlation times of record, more than a run's ``max_time`` at the 10-30 sqrt(d/g)
    measured in 100 d boxes), at most ``max_time``, at the engine's measured cost per
    step and per grain-step (:data:`sedtrans.slurm.STEP_SECONDS`, ``GRAIN_STEP_SECONDS``),
    plus the start of each segment; ``done_time`` (√(d/g)) of it already run (an interrupted
    run's finished segments) is not counted."""
    averaging = control.average_time if control.target_error is None else control.max_time
    simulated = min(control.max_time, control.min_transient + MIN_TARGET_BLOCKS * control.block_time + averaging)
    simulated = max(0.0, simulated - done_time)
    per_step = STEP_SECONDS + GRAIN_STEP_SECONDS * scene.n_grains / int(control.nprocs)
    segments = math.ceil(simulated / control.segment_time)
    return simulated / scene.resolved.timestep * per_step + segments * SEGMENT_START_SECONDS


def _bed_seconds(scene, control) -> float:
    per_step = STEP_SECONDS + GRAIN_STEP_SECONDS * scene.n_grains / int(control.nprocs)
    return BED_STRETCHES * control.settle_time / scene.resolved.timestep * per_step


def _medium(density_ratio: float) -> str:
    """``bed load`` below :data:`sedtrans.paper.BED_LOAD_MAX_S`, else ``saltation``."""
    return "bed load" if float(density_ratio) < paper.BED_LOAD_MAX_S else "saltation"


def cost_factors(timing: Path) -> dict:
    """Measured over estimated engine time (:func:`write_timing`'s CSV) per sweep and per
    medium (``bed load``, ``saltation``: the density ratio in the run's name against
    :data:`sedtrans.paper.BED_LOAD_MAX_S`); empty without the file."""
    import csv
    if not Path(timing).exists():
        return {}
    sums: dict = {}
    with open(timing, newline="") as fh:
        for r in csv.DictReader(fh):
            m = re.match(r"s([0-9.eE+-]+)_", r["run"])
            for key in (r["sweep"], *([_medium(m[1])] if m else [])):
                a = sums.setdefault(key, [0.0, 0.0])
                a[0] += float(r["engine_seconds"])
                a[1] += float(r["estimate_seconds"])
    return {k: a / b for k, (a, b) in sums.items() if b > 0}


def estimate(specs: dict, store: Path, cores: int, archive_root: Path | None = None,
             timing: Path | None = None) -> dict:
    """Estimated run time of what is left of a campaign: a sweep taken from the archive
    ``archive_root`` (:func:`sedtrans.archive.taken`) counts 0, an interrupted run only the
    segments it has left; with a ``timing.csv`` (:func:`cost_factors`; default the
    archive's) each sweep's engine cost model is scaled by what its finished runs measured
    (or its medium's).

    Returns
    -------
    dict
        ``sweeps`` {name: (runs left, core-seconds)}, ``core_seconds`` and ``wall_seconds``
        (the sweeps placed longest first on ``cores // nprocs`` workers, as
        :func:`run_campaign` runs them; bed preparation counted once per bed), ``runs``,
        ``archived`` (the sweeps taken from the archive).
    """
    out, beds, total, archived, factors = {}, set(), 0.0, [], {}
    if timing is None and archive_root is not None:
        timing = Path(archive_root) / "timing.csv"
    measured = cost_factors(timing) if timing is not None else {}
    for name, spec in specs.items():
        left, secs = 0, 0.0
        if archive_root is not None and archive.taken(spec, Path(archive_root) / name)[0]:
            out[name] = (0, 0.0)
            archived.append(name)
            continue
        factor = measured.get(name, measured.get(_medium(spec.fixed.get("density_ratio", 2.0)), 1.0))
        for e in sweep.entries(spec):
            d = e.directory(Path(store) / name)
            if (d / "result.h5").exists():
                continue
            left += 1
            secs += factor * run_seconds(e.scene, spec.control,
                                         len(list(d.glob("segments/*/done.json"))) * spec.control.segment_time)
            if e.scene.bed_key() not in beds:
                beds.add(e.scene.bed_key())
                secs += factor * _bed_seconds(e.scene, spec.control)
        out[name] = (left, secs)
        factors[name] = factor
        total += secs
    workers = max(1, cores // max(int(s.control.nprocs) for s in specs.values()))
    loads = [0.0] * workers
    for secs in sorted((v[1] for v in out.values()), reverse=True):
        heapq.heapreplace(loads, loads[0] + secs)
    return {"sweeps": out, "core_seconds": total, "wall_seconds": max(loads), "runs": sum(v[0] for v in out.values()),
            "archived": archived, "factors": factors}


def _hours(seconds: float) -> str:
    return f"{seconds / 3600:.1f} h" if seconds >= 5400 else f"{seconds / 60:.0f} min"


def print_estimate(est: dict, cores: int, file=None) -> None:
    factors = est.get("factors", {})
    for name, (left, secs) in est["sweeps"].items():
        scaled = f" (x{factors[name]:.2f}, as measured)" if left and factors.get(name, 1.0) != 1.0 else ""
        print(f"  {name:<16} {left:3d} runs left, {_hours(secs)} of one core{scaled}"
              + (" (taken from the archive)" if name in est.get("archived", ()) else ""), file=file)
    how = ("engine cost model of sedtrans.slurm scaled by the campaign's measured timing.csv"
           if any(f != 1.0 for f in factors.values()) else "engine cost model of sedtrans.slurm")
    print(f"estimated run time: {_hours(est['wall_seconds'])} on {cores} cores ({est['runs']} runs, "
          f"{_hours(est['core_seconds'])} of one core; {how})", file=file, flush=True)


def taken_from_archive(specs: dict, archive_root: Path, log=None) -> list[str]:
    """The sweeps of a campaign taken from its archive (:func:`sedtrans.archive.taken`),
    each said on ``log``, as is each archived sweep that runs again and why."""
    out = []
    for name, spec in specs.items():
        ok, why = archive.taken(spec, Path(archive_root) / name)
        if ok:
            out.append(name)
            status = read_sweep(Path(archive_root) / name)["status"]
            failed = int((status == "failed").sum())
            print(f"  {name}: taken from the archive {_shown(Path(archive_root) / name)} (not run: {len(status)} runs"
                  + (f", {failed} failed; remove the directory to run them again" if failed else "") + ")", file=log)
        elif why:
            print(f"  {name}: runs again: the archive {_shown(Path(archive_root) / name)} is not this sweep: {why}",
                  file=log)
    return out


def run_campaign(specs: dict, store: Path, cores: int, cache: Path | None = None, log=None,
                 archive_root: Path | None = None, order: list | None = None) -> dict:
    """Run every sweep of a campaign into ``store/<name>``, the sweeps longest first, as
    many at once as ``cores // nprocs`` allows (each sweep's chains then one after
    another).  Resumable.  With ``archive_root``: a sweep taken from the archive
    (:func:`taken_from_archive`) is not run (its counts: ``archived`` True), and every
    other is archived as it finishes (:func:`sedtrans.archive.archive_sweep`).  ``order``:
    only these sweeps, started in this order (default: every sweep, the longest first).
    Returns ``{name: counts}`` (:func:`sedtrans.sweep.run_sweep`)."""
    store = Path(store)
    store.mkdir(parents=True, exist_ok=True)
    taken = taken_from_archive(specs, archive_root, log) if archive_root is not None else []
    counts = {n: {"done": 0, "failed": 0, "skipped": len(sweep.entries(specs[n])), "archived": True} for n in taken}
    est = estimate(specs, store, cores)
    if order is None:
        order = sorted((n for n in specs if n not in taken), key=lambda n: -est["sweeps"][n][1])
    else:
        unknown = [n for n in order if n not in specs]
        if unknown:
            raise ValueError(f"unknown sweep(s) {unknown}: the campaign has {sorted(specs)}")
        order = [n for n in order if n not in taken]
    if any(est["sweeps"][n][0] for n in order):
        engine.liggghts_path()  # before any sweep starts (sweep.run_sweep checks it again for itself)
    workers = max(1, cores // max(int(s.control.nprocs) for s in specs.values()))
    start = time.monotonic()
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(sweep.run_sweep, specs[n], store / n, cores=int(specs[n].control.nprocs),
                               progress=False, cache=cache): n for n in order}
        for fut in as_completed(futures):
            n = futures[fut]
            counts[n] = fut.result()
            c = counts[n]
            print(f"  {n}: {c['done']} done, {c['failed']} failed, {c['skipped']} already finished "
                  f"({(time.monotonic() - start) / 60:.1f} min)", file=log, flush=True)
            if archive_root is not None:
                action, message = archive.archive_sweep(store / n, Path(archive_root) / n)
                print(f"  {n}: archive {_shown(Path(archive_root) / n)} {action}: {message}", file=log, flush=True)
                write_timing(store, {n: specs[n]}, Path(archive_root) / "timing.csv")
    return counts


#: The columns of a campaign's cost table (:func:`write_timing`).
TIMING_COLUMNS = ("sweep", "run", "segments", "engine_seconds", "estimate_seconds")
_LOOP_TIME = re.compile(r"^Loop time of ([0-9.eE+-]+) on (\d+) procs", re.M)


def run_timing(store: Path, specs: dict) -> list[dict]:
    """The measured cost of every finished run of a campaign's store: the engine's own
    ``Loop time`` summed over its segments' logs (core-seconds: times the ranks), beside
    :func:`run_seconds` (the estimate the campaign printed).  A run's bed preparation (cached,
    shared by the runs of a bed) is not in it."""
    rows = []
    for name, spec in specs.items():
        for e in sweep.entries(spec):
            d = e.directory(Path(store) / name)
            if not (d / "result.h5").exists():
                continue
            logs = sorted(d.glob("segments/*/log.liggghts"))
            loops = [float(sec) * int(ranks) for log in logs for sec, ranks in _LOOP_TIME.findall(log.read_text(errors="replace"))]
            rows.append({"sweep": name, "run": d.name, "segments": len(logs), "engine_seconds": sum(loops),
                         "estimate_seconds": run_seconds(e.scene, spec.control)})
    return rows


def write_timing(store: Path, specs: dict, path: Path) -> list[dict]:
    """:func:`run_timing` into the CSV ``path`` (in a campaign's archive), merged with the rows
    already there: a run measured before (on another machine, whose store is gone) keeps its
    row; one measured again is replaced.  Returns the rows written."""
    import csv
    path = Path(path)
    old = {}
    if path.exists():
        with open(path, newline="") as fh:
            old = {(r["sweep"], r["run"]): r for r in csv.DictReader(fh)}
    for r in run_timing(store, specs):
        old[(r["sweep"], r["run"])] = {k: (f"{v:.1f}" if isinstance(v, float) else v) for k, v in r.items()}
    rows = [old[k] for k in sorted(old)]
    if rows:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "w", newline="") as fh:
            wr = csv.DictWriter(fh, fieldnames=TIMING_COLUMNS, lineterminator="\n")
            wr.writeheader()
            wr.writerows(rows)
    return rows


def timing_lines(path: Path) -> list[str]:
    """The report's cost section from a campaign's ``timing.csv`` (:func:`write_timing`):
    per sweep and in all, the engine's core-hours measured against the estimate."""
    import csv
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    by: dict = {}
    for r in rows:
        b = by.setdefault(r["sweep"], [0, 0.0, 0.0])
        b[0] += 1
        b[1] += float(r["engine_seconds"])
        b[2] += float(r["estimate_seconds"])
    total = [sum(v[i] for v in by.values()) for i in range(3)]
    out = ["The engine's own loop time of every finished run, summed over its segments (core-hours; the beds' "
           "preparation, cached and shared, not counted), against the estimate the campaign printed before it "
           "ran (`sedtrans.reproduce.run_seconds`: the engine's cost per step and per grain-step measured on one "
           "free core; the notes say why they differ).",
           "", "| sweep | runs | measured (core-h) | estimated (core-h) | measured / estimated |", "|---|---|---|---|---|"]
    for name, (n, meas, est) in sorted(by.items()) + [("all", total)]:
        out.append(f"| {name} | {n} | {meas / 3600:.2f} | {est / 3600:.2f} | {meas / est:.2f} |")
    return out


#: The columns of a diagnosis table (:func:`diagnose`).
DIAGNOSIS_COLUMNS = ("key", "variant", "runs", "ours", "error", "verdict")


def diagnose(store, keys=None, log=None) -> list[dict]:
    """What moves a headline row: the row recomputed (:func:`sedtrans.paper.headlines`) on
    variants of the store that each isolate one cause the store itself can test.

    ``all``: the store as it is; ``bed 1`` / ``bed 2``: each bed's walks alone, where a sweep
    ``X`` has a second bed ``X-mid`` (the bed-to-bed spread, for one seed per walk);
    ``without <sweep> Θ=<θ>``: every finished run left out in turn (the Θ grid: a verdict
    that rests on one run).  ``keys``: the rows (default: every row whose verdict is not
    *agrees*).  Rows computed without runs (the column solver's) have no variant.

    Returns one dict per (row, variant): :data:`DIAGNOSIS_COLUMNS`, ``verdict`` its class.
    """
    st = paper.load(store)
    base = {r.key: r for r in paper.headlines(st)}
    keys = [k for k, r in base.items() if verdict_class(r.verdict) != "agrees"] if keys is None else list(keys)
    unknown = sorted(set(keys) - set(base))
    if unknown:
        raise ValueError(f"unknown headline key(s) {unknown}: known are {sorted(base)}")
    finished = sum(int(t.finished.sum()) for t in st.values())

    def rows_of(variant: str, variant_store: dict, runs: int) -> list[dict]:
        got = {r.key: r for r in paper.headlines(variant_store)}
        return [{"key": k, "variant": variant, "runs": runs, "ours": float(got[k].ours), "error": float(got[k].error),
                 "verdict": verdict_class(got[k].verdict)} for k in keys]

    out = rows_of("all", st, finished)
    pairs = [n for n in st if f"{n}-mid" in st]
    if pairs:
        mids = {f"{n}-mid" for n in pairs}
        for label, drop in (("bed 1 (" + ", ".join(pairs) + ")", mids),
                            ("bed 2 (" + ", ".join(sorted(mids)) + ")", set(pairs))):
            sub = {n: t for n, t in st.items() if n not in drop}
            out += rows_of(label, sub, sum(int(t.finished.sum()) for t in sub.values()))
    for name, t in st.items():
        for i in np.flatnonzero(t.finished):
            keep = np.ones(len(t), bool)
            keep[i] = False
            sub = dict(st)
            sub[name] = t.select(keep)
            out += rows_of(f"without {name} Θ={float(t['shields'][i]):g}", sub, finished - 1)
            if log is not None:
                print(f"  diagnose: without {name} Θ={float(t['shields'][i]):g}", file=log, flush=True)
    return out


def diagnosis_lines(rows: list[dict]) -> list[str]:
    """Per row of :func:`diagnose`: the value and verdict on the whole store, on each bed,
    and the range over the leave-one-run-out variants with the runs whose removal changes
    the verdict."""
    out = ["| result | all runs | bed 1 | bed 2 | leaving one run out: range | verdict changes without |",
           "|---|---|---|---|---|---|"]
    for key in dict.fromkeys(r["key"] for r in rows):
        mine = [r for r in rows if r["key"] == key]
        whole = mine[0]
        beds = [r for r in mine if r["variant"].startswith("bed ")]
        loo = [r for r in mine if r["variant"].startswith("without ")]
        cell = lambda r: f"{_fmt(r['ours'], r['error'])} ({r['verdict']})"
        vals = [r["ours"] for r in loo if np.isfinite(r["ours"])]
        flips = [r["variant"][len("without "):] for r in loo if r["verdict"] != whole["verdict"]]
        out.append(_table_row((key, cell(whole), cell(beds[0]) if beds else "—", cell(beds[1]) if len(beds) > 1 else "—",
                               f"{min(vals):.3g} – {max(vals):.3g}" if vals else "—",
                               ", ".join(flips) if flips else "none")))
    return out


def exchange_lag_lines(rows: list[dict]) -> list[str]:
    """:func:`sedtrans.paper.exchange_by_lag` as a table: one row per run, one column per range."""
    tops = sorted({r["max_lag"] for r in rows})
    out = ["| Θ | record | " + " | ".join(f"lags ≤ {x:g}" if np.isfinite(x) else "all lags" for x in tops) + " |",
           "|---|---|" + "---|" * len(tops)]
    for th in sorted({r["shields"] for r in rows}):
        mine = {r["max_lag"]: r for r in rows if r["shields"] == th}
        cells = [_fmt(mine[x]["exchange_time"], mine[x]["exchange_time_err"]) if x in mine else "—" for x in tops]
        out.append(f"| {th:g} | {next(iter(mine.values()))['record']:.0f} | " + " | ".join(cells) + " |")
    return out


def hop_lines(rows: list[dict]) -> list[str]:
    """:func:`sedtrans.paper.hop_height_by_average` as a table: a row per average, a column per density ratio."""
    ss = sorted({r["density_ratio"] for r in rows})
    out = ["| <w^2> averaged | " + " | ".join(f"s = {s:g} (Theta {next(r['shields'] for r in rows if r['density_ratio'] == s):g})"
                                             for s in ss) + " |", "|---|" + "---|" * len(ss)]
    for avg in dict.fromkeys(r["average"] for r in rows):
        mine = {r["density_ratio"]: r for r in rows if r["average"] == avg}
        out.append(f"| {avg} | " + " | ".join(f"{mine[s]['ratio']:.3g} ({mine[s]['grains']:.3g} grains)" if s in mine
                                               else "—" for s in ss) + " |")
    return out


def mu_ratio_lines(rows: list[dict]) -> list[str]:
    """:func:`sedtrans.paper.mu_ratio_by_range` as a table: one row per range of √(Θ/Θ_d)."""
    out = ["| sqrt(Theta/Theta_d) | runs | mu_s/mu_d |", "|---|---|---|"]
    for r in rows:
        lo, hi = r["low"], r["high"]
        rng = ("every run" if lo == 0 and not np.isfinite(hi) else f"≤ {hi:g}" if lo == 0
               else f"> {lo:g}" if not np.isfinite(hi) else f"{lo:g} – {hi:g}")
        val = _fmt(r["mu_ratio"], r["mu_ratio_err"]) if np.isfinite(r["mu_ratio"]) else f"— ({r['reason']})"
        out.append(f"| {rng} | {r['runs']} | {val} |")
    return out


def _values(vals) -> str:
    """Distinct values, as the report's setup section shows them: one, a few, or a range."""
    vals = [v for v in vals if v is not None]
    if not vals:
        return "the default"
    if all(isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool) for v in vals):
        u = sorted({float(f"{float(v):.4g}") for v in vals})
        return f"{u[0]:g}" if len(u) == 1 else ", ".join(f"{x:g}" for x in u) if len(u) <= 4 else f"{u[0]:g}–{u[-1]:g}"
    u = sorted({str(v) for v in vals})
    return ", ".join(u)


def setup_lines(st: dict) -> list[str]:
    """How the store's finished runs were made, read from each run's own result (its scene,
    control and time step; the fluid's numerics as :meth:`Scene.resolved` gives them for the
    scene, which its key fixes): the values every run shares, or their range."""
    from collections import Counter
    from .export import scene_of
    got: dict = {}
    stops: Counter = Counter()
    for t in st.values():
        for i in np.flatnonzero(t.finished):
            r = t.result(int(i))
            sc = scene_of(r)
            rn = sc.resolved
            for key, v in (("box", f"{sc.length:g} d × {sc.width:g} d, {sc.geometry}"),
                           ("box height (d)", sc.box_height), ("bed depth (d)", sc.bed_depth),
                           ("density ratio s", sc.density_ratio), ("R_e", sc.reynolds),
                           ("polydispersity", sc.polydispersity), ("contact stiffness", sc.stiffness),
                           ("restitution damping", sc.damping), ("friction", sc.friction), ("seeds", sc.seed),
                           ("steps per contact", rn.steps_per_contact), ("time step (√(d/g))", r.attrs.get("timestep")),
                           ("fluid solve every (steps)", rn.update_every), ("drag sampled every (steps)", rn.sample_every),
                           ("fluid force held (steps)", rn.hold_every), ("fluid window (blocks)", rn.window),
                           ("neighbour skin (d)", rn.skin),
                           ("deep bed frozen below (d)", "none: every grain moves" if rn.frozen_depth is None
                            else rn.frozen_depth),
                           ("fluid inertia", str(rn.fluid_inertia)), ("fluctuations", str(sc.fluctuations)),
                           *((f"control: {k}", r.attrs.get(f"control.{k}")) for k in
                             ("settle_time", "min_transient", "average_time", "min_average_time", "max_time",
                              "target_error", "segment_time", "block_time"))):
                got.setdefault(key, []).append(v)
            stops[str(r.attrs.get("stop_reason", "unknown"))] += 1
    if not got:
        return ["No finished run."]
    out = [f"Read from the {sum(stops.values())} finished runs' own results (times in √(d/g)); the fluid's numerics "
           "as `Scene.resolved` gives them for each run's scene. A run stops at: "
           + ", ".join(f"{k} ({n})" for k, n in sorted(stops.items())) + ".", "", "| | |", "|---|---|"]
    out += [f"| {k} | {_values(v)} |" for k, v in got.items()]
    return out


def _shown(path: Path) -> str:
    """A path as the report and the log show it: relative to the repository root when inside it."""
    path = Path(path)
    try:
        return str(path.resolve().relative_to(repo_root()))
    except ValueError:
        return str(path)


def _fmt(v: float, e: float = math.nan) -> str:
    if not np.isfinite(v):
        return "—"
    return f"{v:.3g} ± {e:.2g}" if np.isfinite(e) else f"{v:.3g}"


def _table_row(cells) -> str:
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def _store_commits(st: dict) -> list[str]:
    commits = set()
    for t in st.values():
        for p in t.result_paths:
            if p is not None:
                commits.add(str(read_result(p).attrs.get("git_commit", "unknown"))[:10])
                break
    return sorted(commits)


#: The classes of a verdict, by the words it starts with (:func:`sedtrans.paper.verdict` and
#: the rows :func:`sedtrans.paper.headlines` words itself).
VERDICTS = ("agrees", "differs", "not measured")


def verdict_class(verdict: str) -> str:
    """The class of a headline's verdict: the one of :data:`VERDICTS` it starts with."""
    for word in VERDICTS:
        if verdict.startswith(word):
            return word
    raise ValueError(f"verdict {verdict!r}: starts with none of {', '.join(VERDICTS)}")


def compare_rows(rows, reference_rows) -> list[dict]:
    """The headline rows of a store beside those of a reference store, matched by key.

    Parameters
    ----------
    rows, reference_rows : list of sedtrans.paper.Headline
        The rows of the store and of the reference (:func:`sedtrans.paper.headlines`), each
        key once.

    Returns
    -------
    list of dict
        One per key of either, in the order of ``rows`` (a key of the reference alone after
        the key it follows there): ``key``, ``what`` and ``figure`` (of the first side, this
        store then the reference, whose row is measured: a row without runs has a short
        description), ``present`` ("both", "here": in ``rows`` only, "reference"), then per
        side ``ours``, ``error``, ``verdict`` (in full), ``word`` (its class,
        :func:`verdict_class`) and ``setup``, the reference's prefixed ``reference_`` (NaN and
        "" on the side without the row); and ``moved``: the row is on both sides and its
        verdict's class changed.
    """
    sides = {}
    for name, rs in (("here", rows), ("reference", reference_rows)):
        keys = [r.key for r in rs]
        twice = sorted({k for k in keys if keys.count(k) > 1})
        if twice:
            raise ValueError(f"{name} rows: key(s) {', '.join(twice)} more than once: rows are matched by key")
        sides[name] = {r.key: r for r in rs}
    here, ref = sides["here"], sides["reference"]
    order = list(here)
    for i, r in enumerate(reference_rows):
        if r.key not in here:
            before = [k.key for k in reference_rows[:i] if k.key in order]
            order.insert(order.index(before[-1]) + 1 if before else 0, r.key)
    out = []
    for key in order:
        mine, theirs = here.get(key), ref.get(key)
        pair = [r for r in (mine, theirs) if r is not None]
        shown = next((r for r in pair if verdict_class(r.verdict) != "not measured"), pair[0])
        row = {"key": key, "what": shown.what, "figure": shown.figure,
               "present": "both" if len(pair) == 2 else "here" if mine is not None else "reference"}
        for prefix, r in (("", mine), ("reference_", theirs)):
            row.update({f"{prefix}ours": r.ours if r else math.nan, f"{prefix}error": r.error if r else math.nan,
                        f"{prefix}verdict": r.verdict if r else "",
                        f"{prefix}word": verdict_class(r.verdict) if r else "", f"{prefix}setup": r.setup if r else ""})
        row["moved"] = row["present"] == "both" and row["word"] != row["reference_word"]
        out.append(row)
    return out


def comparison_lines(comparison: list[dict], reference_name: str) -> list[str]:
    """A comparison of :func:`compare_rows` as markdown: the count of verdicts that moved
    (between agrees and differs, and to or from not measured), the table (each side's value
    ± error and verdict class) and every moved verdict in full on both sides with its runs,
    which say why it moved.  ``reference_name`` names the reference's side (its store, as
    :func:`_shown` gives it)."""
    both = [c for c in comparison if c["present"] == "both"]
    moved = [c for c in both if c["moved"]]
    alone = {side: sum(c["present"] == side for c in comparison) for side in ("here", "reference")}
    unmeasured = {way: sum(c[side] == "not measured" for c in moved) for way, side in
                  (("to", "word"), ("from", "reference_word"))}
    count = (f"**{len(moved)} of {len(both)} verdicts moved** between `{reference_name}` and this store: "
             f"{len(moved) - unmeasured['to'] - unmeasured['from']} between agrees and differs, {unmeasured['to']} "
             f"to not measured, {unmeasured['from']} from not measured")
    if alone["reference"] or alone["here"]:
        count += (f"; {alone['reference']} result(s) only in `{reference_name}`, {alone['here']} only here "
                  "(some rows are made only when their runs are in the store)")
    lines = [count + ".", "", f"| result | Fig. | `{reference_name}` | verdict | here | verdict | moved |",
             "|---|---|---|---|---|---|---|"]
    for c in comparison:
        how = (f"{c['reference_word']} → {c['word']}" if c["moved"] else "no" if c["present"] == "both" else
               "only here" if c["present"] == "here" else f"only in `{reference_name}`")
        cells = (c["what"], c["figure"], _fmt(c["reference_ours"], c["reference_error"]), c["reference_word"] or "—",
                 _fmt(c["ours"], c["error"]), c["word"] or "—", how)
        lines.append(_table_row(cells))
    if moved:
        lines += ["", "The verdicts that moved, in full (the numbers and the runs say why):", ""]
        lines += [f"- `{c['key']}`: in `{reference_name}` {c['reference_verdict']} ({c['reference_setup']}); "
                  f"here {c['verdict']} ({c['setup']})." for c in moved]
    return lines


# ---- the table issue 28 read ---------------------------------------------------------

#: The report the paper-size campaign's is also set beside: REPRODUCTION.md at this commit, the
#: table issue 28 read (``make reproduce-quick`` at 207f4bf, 2026-12-15: 100 d boxes, one seed,
#: the analysis's definitions of then; 12 of 20 agree).  Its table is kept as data,
#: ``reproduce/store/legacy/<commit>.csv`` (:func:`write_legacy`), so that a report never reads git history.
LEGACY_COMMIT = "e8dc7d4"

#: The rows of that table whose definition has changed since: its key -> (the key(s) of today's rows
#: that replace it, how the definition changed).  Every other key of that table is today's, with its definition.
LEGACY_KEYS = {
    "exponent_water": (("local_exponent_water", "flux_linearity_water"),
                       "then a fitted exponent beta against 3/2, Theta_d fixed from the lowest runs; now the local "
                       "exponent against Eq. 40 at our mu's, and the linearity of q_sat/sqrt(Theta) (Eq. 41)"),
    "exponent_air": (("flux_linearity_air",), "then a fitted exponent beta against 1; now the linearity of q_sat in "
                                              "Theta (Eq. 46)"),
    "threshold_water": (("threshold_water",), "then the zero of q_sat/sqrt(Theta) through the lowest runs; now Eq. 40 "
                                              "fitted to every moving run"),
    "threshold_air": (("threshold_air",), "then the zero of q_sat through the four lowest runs; now the flux law with "
                                          "a free zero fitted to every moving run"),
    "threshold_trend": (("threshold_trend",), "then a power law fitted to every density ratio; now the exponent "
                                              "through Theta_d at s = 2 and 2000, as the paper's -0.49 is made"),
    "focal_air": (("focal_air",), "then any rise of z0 with u_* (ln z0 linear in 1/u_*); now a crossing of the u(z) "
                                  "profiles that Eq. 47 places"),
    "focal_water": (("focal_water",), "as for air"),
    "u_slope_water": (("ubar_log_slope_water",), "then a slope > 0 of u_bar in sqrt(Theta/Theta_d); now the log-slope "
                                                 "d ln u_bar / d ln u_* against Eq. 38's on the same points"),
    "u_change_air": (("ubar_log_slope_air",), "then (max - min)/mean of u_bar over every air run; now the log-slope "
                                              "d ln u_bar / d ln u_* over 1 < sqrt(Theta/Theta_d) <= 2"),
}

#: The columns of a legacy table (:func:`write_legacy`, :func:`legacy_rows`).
LEGACY_COLUMNS = ("key", "legacy_key", "figure", "what", "paper", "ours", "error", "setup", "verdict", "change")


def _split_row(line: str) -> list[str]:
    """The cells of a markdown table row (a pipe escaped as ``\\|`` stays in its cell)."""
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))]


def _number(cell: str) -> tuple[float, float]:
    """A table cell "v ± e", "v" or "—" as (v, e), NaN where absent."""
    m = re.fullmatch(r"([-+0-9.eE]+)(?: ± ([-+0-9.eE]+))?", cell.strip())
    if m is None:
        return math.nan, math.nan
    return float(m.group(1)), float(m.group(2)) if m.group(2) else math.nan


def parse_report(text: str) -> list[dict]:
    """The headline table of a REPRODUCTION.md, each row with its key.

    Columns are read by their header's names (``result``, ``Fig.``, ``paper``, ``ours``, the
    one starting ``runs``, ``verdict``); the keys are the list under the table (each line
    starting "- `key`"), in the table's order.  Raises ValueError when the report has no
    such table, or when its rows and keys do not pair up.
    """
    lines = text.splitlines()
    head = next((i for i, ln in enumerate(lines) if ln.startswith("| result | Fig. |")), None)
    if head is None:
        raise ValueError("no headline table (a line starting '| result | Fig. |')")
    names = _split_row(lines[head])
    col = {n: names.index(n) for n in ("result", "Fig.", "paper", "ours", "verdict")}
    col["runs"] = next(i for i, n in enumerate(names) if n.startswith("runs"))
    rows, i = [], head + 2
    while i < len(lines) and lines[i].startswith("|"):
        rows.append(_split_row(lines[i]))
        i += 1
    keys = []
    for ln in lines[i:]:
        if ln.startswith("## "):
            break
        m = re.match(r"- `(\w+)`", ln)
        if m and m.group(1) not in keys:
            keys.append(m.group(1))
    if len(keys) != len(rows):
        raise ValueError(f"{len(rows)} table rows against {len(keys)} keys listed under the table")
    out = []
    for key, cells in zip(keys, rows):
        ours, err = _number(cells[col["ours"]])
        out.append({"key": key, "figure": cells[col["Fig."]], "what": cells[col["result"]],
                    "paper": cells[col["paper"]], "ours": ours, "error": err, "setup": cells[col["runs"]],
                    "verdict": cells[col["verdict"]]})
    return out


def legacy_path(commit: str = LEGACY_COMMIT) -> Path:
    return repo_root() / "reproduce" / "store" / "legacy" / f"{commit}.csv"


def write_legacy(commit: str = LEGACY_COMMIT, path: Path | None = None) -> Path:
    """Keep the headline table of REPRODUCTION.md at ``commit`` (``git show``) as CSV, each row
    under today's key(s) (:data:`LEGACY_KEYS`: a row whose definition changed is written once
    per key that replaces it, with the change)."""
    import csv
    import subprocess
    text = subprocess.run(["git", "show", f"{commit}:REPRODUCTION.md"], cwd=repo_root(), check=True,
                          capture_output=True, text=True).stdout
    path = Path(path) if path is not None else legacy_path(commit)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        fh.write(f"# the headline table of REPRODUCTION.md at {commit}, kept by "
                 f"python -m sedtrans.reproduce legacy {commit}\n")
        wr = csv.DictWriter(fh, fieldnames=LEGACY_COLUMNS, lineterminator="\n")
        wr.writeheader()
        for r in parse_report(text):
            keys, change = LEGACY_KEYS.get(r["key"], ((r["key"],), ""))
            for key in keys:
                wr.writerow({**r, "key": key, "legacy_key": r["key"], "change": change,
                             "ours": f"{r['ours']:.6g}", "error": f"{r['error']:.6g}"})
    return path


def legacy_rows(path: Path) -> list:
    """The rows of a legacy table (:func:`write_legacy`) as :class:`sedtrans.paper.Headline`,
    each under today's key; a changed definition in its ``caveat``."""
    import csv
    with open(path, newline="") as fh:
        body = [ln for ln in fh if not ln.startswith("#")]
    return [paper.Headline(key=r["key"], figure=r["figure"], what=r["what"], paper=math.nan,
                           ours=float(r["ours"]), error=float(r["error"]), setup=r["setup"], verdict=r["verdict"],
                           paper_text=r["paper"], caveat=r["change"])
            for r in csv.DictReader(body)]


def default_legacy(store) -> Path | None:
    """The legacy table a report sets beside its own when none is named: the table issue 28
    read (:data:`LEGACY_COMMIT`), for the paper-size campaign's store or archive only; else None."""
    path = legacy_path()
    full = (archive_dir("full"), repo_root() / CAMPAIGNS["full"][1])
    return path if path.exists() and any(_same_store(store, s) for s in full) else None


def legacy_lines(rows, path: Path) -> list[str]:
    """The section of a report setting ``rows`` beside the legacy table at ``path``: the
    definitions that changed, then :func:`comparison_lines`."""
    today = {r.key: r.what for r in rows}
    # today's description on both sides: the old one is of a definition that may have changed (listed first)
    old = [dataclasses.replace(r, what=today.get(r.key, r.what)) for r in legacy_rows(path)]
    name = f"REPRODUCTION.md at {path.stem}"
    changed = {}
    for r in old:
        if r.caveat:
            changed.setdefault(r.caveat, []).append(r.key)
    out = [f"The results above beside the table of `{name}` (`{_shown(path)}`), which this campaign was planned "
           "against: the quick campaign of then, in 100 d boxes, with the analysis's definitions of then. Where a definition has "
           "changed, its row stands beside today's row(s) that replace it:", ""]
    out += [f"- {', '.join(f'`{k}`' for k in keys)}: {change}." for change, keys in changed.items()]
    return out + [""] + comparison_lines(compare_rows(rows, old), name)


def notes_path(store) -> Path | None:
    """The hand-written notes of a campaign's report, ``reproduce/notes/<campaign>.md``, when
    ``store`` is that campaign's archive or its store under ``results/``; else None (a report
    of any other store has no notes: they would be about other runs)."""
    root = repo_root()
    for c in ARCHIVED:
        if _same_store(store, archive_dir(c)) or _same_store(store, root / CAMPAIGNS[c][1]):
            return root / "reproduce" / "notes" / f"{c}.md"
    return None


def _same_store(a: Path, b: Path) -> bool:
    return Path(a).resolve() == Path(b).resolve()


def default_reference() -> Path | None:
    """The store a report's rows are set beside when none is named: the quick campaign's
    archive when it holds every sweep of ``reproduce/quick`` (a report of that archive
    itself has none, :func:`write_report`); else None."""
    quick = archive_dir("quick")
    return quick if paper.holds_campaign(quick, "quick") else None


def _reference_title(reference: Path) -> str:
    """The comparison's heading: the campaign whose archive or store ``reference`` is, else its path."""
    for campaign, (_, store) in CAMPAIGNS.items():
        stores = [repo_root() / store] + ([archive_dir(campaign)] if campaign in ARCHIVED else [])
        if any(_same_store(reference, s) for s in stores):
            return f"Beside the {campaign} campaign"
    return f"Beside `{_shown(reference)}`"


def write_report(store: Path, output: Path, figure_dir: Path, notes: Path | None = None,
                 reference: Path | None = None, legacy: Path | None = None) -> Path:
    """Write ``output`` (REPRODUCTION.md) and the figures into ``figure_dir`` from ``store``
    (a campaign store or its archive).  Every byte of the report is a function of the
    store, the code and ``notes``: the store is named relative to the repository root (its
    name says the campaign: ``reproduce/store/full``), the runs' commits are read from it,
    and no date is written, so a campaign's report and one regenerated from its archive are
    the same file.  With ``reference``, another store (the same store is ignored), the
    report's rows are set beside the reference's (:func:`compare_rows`) in a section of
    their own, a function of the two stores; with ``legacy``, a table kept by
    :func:`write_legacy`, beside that table too (:func:`legacy_lines`)."""
    import matplotlib
    matplotlib.use("Agg")
    store, output, figure_dir = Path(store), Path(output), Path(figure_dir)
    st = paper.load(store)
    ref_st = paper.load(reference) if reference is not None and not _same_store(reference, store) else None
    rows = paper.headlines(st)
    pngs = figures.save_all(st, figure_dir)
    try:
        rel = figure_dir.resolve().relative_to(output.parent.resolve())
    except ValueError:
        rel = figure_dir.resolve()
    agree = sum(verdict_class(r.verdict) == "agrees" for r in rows)
    lines = [
        "# Reproduction of Durán, Andreotti & Claudin, Phys. Fluids 24, 103306 (2012)",
        "",
        f"Generated by `python -m sedtrans.reproduce report` from the store `{_shown(store)}`"
        f"; runs made at commit(s) {', '.join(f'`{c}`' for c in _store_commits(st)) or 'none'}. Regenerate it "
        "rather than edit it (hand-written notes live in `reproduce/notes/<campaign>.md`).",
        "",
        f"**{agree} of {len(rows)} headline results agree.** Each result is computed as the paper defines it "
        "(the row and `sedtrans.paper` cite the equation, section or figure). A verdict is computed from the numbers "
        "of its row: *agrees* when the paper's value lies within max(2σ, the band) of ours, *differs* otherwise, "
        "with the ratio (or the difference) and the distance in σ. The band is the tolerance the paper's value "
        "supports as stated: a stated number, a rounded classical value, a reading of a figure, or the paper's "
        "model evaluated on our runs; each is listed below the table with its reason "
        "(`sedtrans.paper.PAPER`). Errors are standard errors: within a run by blocking grown until the estimate "
        "plateaus (`sedtrans.blocking`; the runs column counts the runs whose q_sat error reached its plateau, "
        "the others' errors are lower bounds), fits scaled by √χ²_red when the scatter (seed to seed, run to run) "
        "exceeds the error bars.",
        "",
        "| result | Fig. | paper | kind | ours | runs (box, averaging, seeds, error plateaus) | verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        cells = (r.what, r.figure, r.paper_text or _fmt(r.paper), r.kind, _fmt(r.ours, r.error), r.setup, r.verdict)
        lines.append(_table_row(cells))
    lines += ["", "What each paper value is, and the band its reading supports:", ""]
    lines += [f"- `{r.key}` ({r.kind}): {r.note}. Band: {r.tolerance}." for r in rows]
    caveats = [r for r in rows if r.caveat]
    if caveats:
        lines += ["", "About our values:", ""]
        lines += [f"- `{r.key}`: {r.caveat}." for r in caveats]
    if ref_st is not None:
        name = _shown(reference)
        lines += ["", f"## {_reference_title(reference)}", "",
                  f"The results above beside the same results from the store `{name}` (runs made at commit(s) "
                  f"{', '.join(f'`{c}`' for c in _store_commits(ref_st)) or 'none'}), matched by their key (the list "
                  "above): each side's value and the class of its verdict (agrees, differs, not measured). A verdict "
                  "*moved* when its class changed.", ""]
        lines += comparison_lines(compare_rows(rows, paper.headlines(ref_st)), name)
    if legacy is not None:
        lines += ["", f"## Beside the earlier report (REPRODUCTION.md at {Path(legacy).stem})", ""]
        lines += legacy_lines(rows, Path(legacy))
    lines += ["", "## How the runs were made", ""] + setup_lines(st)
    if (store / "timing.csv").exists():
        lines += ["", "## What the campaign cost", ""] + timing_lines(store / "timing.csv")
    lines += ["", "## Figures", ""]
    lines += [f"![{p.stem}]({rel / p.name})" for p in pngs]
    if notes is not None and Path(notes).exists():
        text = relinked(Path(notes).read_text().strip(), Path(notes).parent, output.parent)
        lines += ["", "## Notes", "", text]
    output.write_text("\n".join(lines) + "\n")
    return output


#: A Markdown link's target: ``](target)`` or ``](target#anchor)``.
_LINK = re.compile(r"\]\((?P<target>[^)\s#]+)(?P<anchor>#[^)\s]*)?\)")


def relinked(text: str, source_dir: Path, target_dir: Path) -> str:
    """``text`` (Markdown written in ``source_dir``) with its relative link targets rewritten
    to point at the same files from ``target_dir``: the notes of ``reproduce/notes/`` read
    from the report at the repository root.  URLs (``scheme:``) and absolute paths are kept."""
    def fix(m: re.Match) -> str:
        target = m["target"]
        if re.match(r"[A-Za-z][A-Za-z0-9+.-]*:", target) or target.startswith("/"):
            return m[0]
        moved = os.path.relpath(Path(source_dir).resolve() / target, Path(target_dir).resolve())
        return f"]({Path(moved).as_posix()}{m['anchor'] or ''})"
    return _LINK.sub(fix, text)


# ---- the coverage of the error bars -------------------------------------------------

#: Window lengths of the coverage check (√(d/g)): the window table's 50-200 (docs/accuracy.md, "How long to average") and
#: the longer windows a plateau needs.
COVERAGE_WINDOWS = (50.0, 100.0, 200.0, 400.0, 800.0)


#: The shortest rest of the records a window of the coverage check is held against, in windows.
COVERAGE_REST = 1.0


def coverage(store, windows=COVERAGE_WINDOWS, confidence: float = 0.95) -> list[dict]:
    """How often a window's error bar covers the converged flux, before and after.

    For each scene of the store that transports (:data:`sedtrans.paper.MIN_MOVING_GRAINS`;
    its runs differing only by seed pooled; a walk's branches apart), the steady record of
    every run [t_steady, t_end) is cut into consecutive windows of each length.  Each window
    is held against the mean of the rest of the scene's records (every other sample, weighted
    by time), so that a window is never part of what it is compared with; a window whose rest
    is shorter than :data:`COVERAGE_REST` windows is not counted.  It covers when the
    difference is within its ``confidence`` interval widened by √(1 + T/T_rest) for the rest's
    own error (the same error per unit time): by :func:`sedtrans.blocking.window` (Student's t
    on its blocks; "after"), and by :func:`sedtrans.blocking.fixed_block_error` (± the normal
    quantile; "before").  The rest includes the window's neighbours, whose slow wander it
    shares: a bias towards covering, small when the rest is long.

    Returns
    -------
    list of dict
        Per scene and window length: ``sweep``, ``density_ratio``, ``shields``, ``runs``,
        ``window``, ``windows`` (counted), ``converged`` (the mean of the whole records) and
        its standard error (seed-to-seed, NaN with one run), ``plateau`` (fraction of windows with a plateau), ``after``,
        ``after_plateau`` (the coverage among them), ``before``, ``band`` (three binomial
        standard deviations of ``confidence`` over that many windows), ``rms`` (of the
        windows' deviation from their rest, over √(1 + T/T_rest), relative to the converged
        value), ``error_after`` and
        ``error_before`` (their median relative errors).
    """
    z = float(stats.norm.ppf(0.5 + 0.5 * confidence))
    out = []
    for name, table in paper.load(store).items():
        # runs that transport (paper.MIN_MOVING_GRAINS): a record decaying to rest has no converged flux to cover
        t = table.select(table.finished & (table["n"] * table["length"] * table["width"] >= paper.MIN_MOVING_GRAINS))
        scenes: dict = {}
        branch = t["branch"] if "branch" in t else np.full(len(t), "")
        for i in range(len(t)):    # runs that differ by seed only are one scene
            key = (float(t["density_ratio"][i]), float(t["shields"][i]), str(branch[i]))
            scenes.setdefault(key, []).append(t.result(i))
        for (s, th, _), results in sorted(scenes.items()):
            series = [(r.timeseries["t"], r.timeseries["q"], float(r.summary["t_steady"]), float(r.summary["t_end"]))
                      for r in results]
            whole = [blocking.window(tt, q, a, b) for tt, q, a, b in series]
            weights = np.array([w.duration for w in whole])
            means = np.array([w.mean for w in whole])
            converged = float(np.sum(means * weights) / weights.sum())
            conv_err = analysis.seed_average(means)[1] if len(whole) > 1 else math.nan
            scale = abs(converged) if converged != 0 else math.nan   # relative values; none without transport
            total, span = float(np.sum(means * weights)), float(weights.sum())
            for length in windows:
                cut = [(tt, q, a0, a0 + length) for tt, q, a, b in series for a0 in np.arange(a, b - length + 1e-9,
                                                                                            length)]
                cut = [c for c in cut if np.sum((c[0] >= c[2] - 1e-9) & (c[0] < c[3] - 1e-9)) >= blocking.MIN_BLOCKS]
                new = [blocking.window(tt, q, a, b) for tt, q, a, b in cut]
                keep = [k for k, w in enumerate(new) if span - w.duration >= COVERAGE_REST * length]
                if not keep:
                    continue
                cut, new = [cut[k] for k in keep], [new[k] for k in keep]
                old = [blocking.fixed_block_error(tt, q, a, b) for tt, q, a, b in cut]
                rest = np.array([(total - w.mean * w.duration) / (span - w.duration) for w in new])
                widen = np.array([math.sqrt(1.0 + w.duration / (span - w.duration)) for w in new])
                dev = np.array([w.mean for w in new]) - rest
                half = np.array([w.interval(confidence)[1] - w.mean for w in new])
                plateau = np.array([w.plateau for w in new])
                after = np.abs(dev) <= half * widen
                before = np.array([abs(m - r) <= z * e * f for (m, e, _), r, f in zip(old, rest, widen)])
                out.append({"sweep": name, "density_ratio": s, "shields": th, "runs": len(results), "window": length,
                            "windows": len(cut), "converged": converged, "converged_err": conv_err,
                            "plateau": float(plateau.mean()), "after": float(after.mean()),
                            "after_plateau": float(after[plateau].mean()) if plateau.any() else math.nan,
                            "before": float(before.mean()),
                            "band": 3.0 * math.sqrt(confidence * (1 - confidence) / len(cut)),
                            "rms": float(np.sqrt(np.mean((dev / widen) ** 2))) / scale,
                            "error_after": float(np.median([w.error for w in new])) / scale,
                            "error_before": float(np.median([e for _, e, _ in old])) / scale})
    return out


def pool_coverage(rows, confidence: float = 0.95) -> list[dict]:
    """The coverage rows (:func:`coverage`, or the strings of its CSV) pooled per medium
    (``bed load``: s < :data:`sedtrans.paper.BED_LOAD_MAX_S`; ``saltation``: above) and window length: ``medium``, ``window``,
    ``scenes``, ``windows``, ``after``, ``before`` (the fractions covering over every window
    of the medium), ``band`` (3 binomial standard deviations of ``confidence`` over them),
    ``understated`` (the median over the scenes of the windows' rms deviation from the
    converged flux over their median error after; 1 for right-sized error bars)."""
    pooled: dict = {}
    for r in rows:
        s, w, n = float(r["density_ratio"]), float(r["window"]), int(r["windows"])
        p = pooled.setdefault((_medium(s), w), {"scenes": 0, "windows": 0, "after": 0.0, "before": 0.0, "ratio": []})
        p["scenes"] += 1
        p["windows"] += n
        p["after"] += n * float(r["after"])
        p["before"] += n * float(r["before"])
        p["ratio"].append(float(r["rms"]) / float(r["error_after"]))
    return [{"medium": m, "window": w, "scenes": p["scenes"], "windows": p["windows"],
             "after": p["after"] / p["windows"], "before": p["before"] / p["windows"],
             "band": 3.0 * math.sqrt(confidence * (1 - confidence) / p["windows"]),
             "understated": float(np.median(p["ratio"]))} for (m, w), p in sorted(pooled.items())]


def plot_coverage(rows, figure: Path, confidence: float = 0.95) -> None:
    """The pooled coverage (:func:`pool_coverage`) against the window length, before and
    after, one panel per medium, with the nominal ``confidence`` and its binomial band."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    pooled = pool_coverage(rows, confidence)
    media = sorted({p["medium"] for p in pooled})
    fig, axes = plt.subplots(1, len(media), figsize=(3.2 * len(media), 3.0), sharey=True, squeeze=False)
    for ax, m in zip(axes[0], media):
        ps = [p for p in pooled if p["medium"] == m]
        w = np.array([p["window"] for p in ps])
        band = np.array([p["band"] for p in ps])
        ax.fill_between(w, confidence - band, np.minimum(1.0, confidence + band), color="0.9", lw=0)
        ax.axhline(confidence, color="0.5", lw=0.8)
        ax.plot(w, [p["after"] for p in ps], "o-", color="C0", label="blocking to a plateau (now)")
        ax.plot(w, [p["before"] for p in ps], "s--", color="C3", mfc="none", label="fixed 5-blocks (before)")
        for p in ps:
            ax.annotate(str(p["windows"]), (p["window"], p["after"]), textcoords="offset points", xytext=(3, -10),
                        fontsize=6, color="C0")
        ax.set_xscale("log")
        ax.set_xticks(w, [f"{x:g}" for x in w])
        ax.minorticks_off()
        ax.set_title(f"{m} ({ps[0]['scenes']} scenes; numbers: windows)", fontsize=8)
        ax.set_xlabel(r"window $/\sqrt{d/g}$")
    axes[0][0].set_ylabel("fraction of 95% intervals covering")
    axes[0][0].set_ylim(0.0, 1.02)
    axes[0][0].legend(fontsize=6, frameon=False, loc="lower right")
    fig.tight_layout()
    fig.savefig(figure, dpi=80)
    plt.close(fig)


#: The columns of the coverage table's CSV (:func:`write_coverage`, ``table``).
COVERAGE_COLUMNS = ("sweep", "density_ratio", "shields", "runs", "window", "windows", "converged", "converged_err",
                    "rms", "error_after", "error_before", "plateau", "after", "after_plateau", "before", "band")


def write_coverage(store, output: Path, figure: Path, confidence: float = 0.95, table: Path | None = None) -> list[dict]:
    """The coverage table (:func:`coverage`) as markdown in ``output`` and its figure (the
    fraction of windows covering the converged flux against the window length, before and
    after, per scene) in ``figure``; with ``table``, its rows as CSV there too (the
    :data:`COVERAGE_COLUMNS`, under a line saying the store, the code's commit and the date,
    for docs/reproduction.md to be generated from).  Returns the rows."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = coverage(store, confidence=confidence)
    if table is not None:
        _write_coverage_csv(rows, Path(table), store)
        plot_coverage(rows, Path(table).with_suffix(".png"), confidence)
    lines = [f"# Coverage of the error bars ({confidence:.0%} intervals of window means of q_sat)", "",
             f"Generated by `python -m sedtrans.reproduce coverage` from `{store}` (code at `{git_commit()[:10]}`). "
             "A window covers when its interval holds the converged flux (the mean of every run's whole steady "
             "record). *after*: `sedtrans.blocking.window` (blocking grown to a plateau, Student's t); *before*: "
             "the fixed 5 sqrt(d/g) blocking (merged while 8 blocks remain). The band is 3 binomial standard "
             "deviations of the nominal coverage.", "",
             "| s | Theta | runs | window | windows | converged | rms off | error (after / before) | plateau | "
             "covered after | after, plateau only | covered before | band |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        conv = f"{r['converged']:.4g}" + (f" ± {r['converged_err']:.2g}" if np.isfinite(r["converged_err"]) else "")
        lines.append(f"| {r['density_ratio']:g} | {r['shields']:g} | {r['runs']} | {r['window']:g} | {r['windows']} | "
                     f"{conv} | {r['rms']:.2%} | {r['error_after']:.2%} / {r['error_before']:.2%} | "
                     f"{r['plateau']:.0%} | {r['after']:.1%} | {r['after_plateau']:.1%} | {r['before']:.1%} | "
                     f"±{r['band']:.1%} |")
    Path(output).write_text("\n".join(lines) + "\n")
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    scenes = sorted({(r["density_ratio"], r["shields"]) for r in rows})
    for k, sc in enumerate(scenes):
        rs = [r for r in rows if (r["density_ratio"], r["shields"]) == sc]
        w = [r["window"] for r in rs]
        ax.plot(w, [r["after"] for r in rs], "o-", color=f"C{k}", label=f"s = {sc[0]:g}, Θ = {sc[1]:g}: after")
        ax.plot(w, [r["before"] for r in rs], "s--", color=f"C{k}", mfc="none", label="before (fixed 5-blocks)")
    ax.axhline(confidence, color="0.5", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel(r"window $/\sqrt{d/g}$")
    ax.set_ylabel("fraction of windows covering")
    ax.legend(fontsize=6, frameon=False)
    fig.tight_layout()
    fig.savefig(figure, dpi=80)
    plt.close(fig)
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m sedtrans.reproduce", description=__doc__.split("\n\n")[0])
    p.add_argument("what", choices=("quick", "full", "coverage", "report", "archive", "timing", "diagnose", "legacy"))
    p.add_argument("campaign", nargs="?", choices=ARCHIVED,
                   help="archive, timing: the campaign whose store is read (default full)")
    p.add_argument("--store", help="the store (default: the campaign's, or for report the default store of "
                                   "sedtrans.paper)")
    p.add_argument("--cores", type=int, default=2, help="core budget (default 2)")
    p.add_argument("--estimate", action="store_true", help="print the estimated run time and stop")
    p.add_argument("--no-report", action="store_true", help="run the campaign only")
    p.add_argument("--sweeps", default=None, help="quick, full, coverage: run only these sweeps (comma-separated "
                                                  "names), started in this order (default: all, the longest first)")
    p.add_argument("--no-run", action="store_true", help="coverage: only the coverage of the store's runs")
    p.add_argument("--keys", default=None, help="diagnose: the rows (comma-separated keys; default the rows that do "
                                                "not agree)")
    p.add_argument("--table", default=None, help="coverage: also write its rows as CSV there and the pooled figure "
                                                 "beside it as .png (e.g. reproduce/coverage/campaign-full.csv, which "
                                                 "the docs are made from)")
    p.add_argument("--output", default=None, help="the report (default REPRODUCTION.md at the repository root; a campaign's "
                   "own report goes there only when its archive is the default store, else into its store)")
    p.add_argument("--reference", default=None,
                   help="the store whose results the report sets beside its own (default: the quick campaign's "
                        "archive when it holds every quick sweep and is not the report's store; none: no comparison)")
    args = p.parse_args(argv)
    if args.campaign is not None and args.what not in ("archive", "timing"):
        p.error(f"a campaign ({args.campaign}) goes with archive or timing only")
    if args.table is not None and args.what not in ("coverage", "diagnose"):
        p.error(f"--table ({args.table}) goes with coverage or diagnose only")
    if args.keys is not None and args.what != "diagnose":
        p.error(f"--keys ({args.keys}) goes with diagnose only")
    if args.reference is not None and args.what in ("archive", "coverage"):
        p.error(f"--reference ({args.reference}) goes with a report: report, quick or full")
    root = repo_root()
    output, figure_dir = report_paths(args.output)
    reference = None if args.reference == "none" else Path(args.reference) if args.reference else default_reference()
    if args.what == "diagnose":
        store = Path(args.store) if args.store else paper.default_store()
        rows = diagnose(store, args.keys.split(",") if args.keys else None, log=sys.stderr)
        if args.table:
            _write_table(Path(args.table), rows, DIAGNOSIS_COLUMNS,
                         f"sedtrans.reproduce diagnose: {len(rows)} (row, variant) pairs of {_shown(Path(store))}")
        print("\n".join(diagnosis_lines(rows)))
        if any(r["key"] == "exchange_time" for r in rows):
            print("\nT_ex (Eq. 54) against the longest lag fitted (inf: all, up to half the record):\n")
            print("\n".join(exchange_lag_lines(paper.exchange_by_lag(store))))
        if any(r["key"] == "mu_ratio" for r in rows):
            print("\nmu_s/mu_d (Eq. 38) at s = 2 against the range of sqrt(Theta/Theta_d) its line is fitted over:\n")
            print("\n".join(mu_ratio_lines(paper.mu_ratio_by_range(store))))
        if any(r["key"] == "hop_height" for r in rows):
            print("\nlambda g/<w^2> at 2 Theta_d against how <w^2> is averaged (u in sqrt(gd)):\n")
            try:
                print("\n".join(hop_lines(paper.hop_height_by_average(store))))
            except ValueError as exc:
                print(f"not computed: {exc}")
        return 0
    if args.what == "report":
        store = Path(args.store) if args.store else paper.default_store()
        _report(store, output, figure_dir, notes_path(store), reference, default_legacy(store))
        return 0
    if args.what == "legacy":
        path = write_legacy()
        print(f"legacy: the headline table of REPRODUCTION.md at {LEGACY_COMMIT} into {_shown(path)} "
              f"({len(legacy_rows(path))} rows under today's keys)")
        return 0
    if args.what == "timing":
        campaign = args.campaign or "full"
        folder, default = CAMPAIGNS[campaign]
        store = Path(args.store) if args.store else root / default
        target = archive_dir(campaign) / "timing.csv"
        rows = write_timing(store, campaign_specs(root / folder), target)
        print(f"timing of campaign {campaign}: {len(rows)} run(s) from {store} into {_shown(target)}")
        print("\n".join(timing_lines(target)[2:]) if rows else "no finished run")
        return 0
    if args.what == "archive":
        campaign = args.campaign or "full"
        folder, default = CAMPAIGNS[campaign]
        store = Path(args.store) if args.store else root / default
        print(f"archive of campaign {campaign}: {store} into {_shown(archive_dir(campaign))}")
        done = archive.archive_campaign(store, archive_dir(campaign), list(campaign_specs(root / folder)))
        return 1 if any(a == "kept" for a, _ in done.values()) else 0   # a refusal; an unfinished sweep is normal
    folder, default = CAMPAIGNS[args.what]
    store = Path(args.store) if args.store else root / default
    table = Path(args.table) if args.table else None
    if args.what == "coverage" and args.no_run:
        return _print_coverage(store, table)
    kept = archive_dir(args.what) if args.what in ARCHIVED else None
    every = campaign_specs(root / folder)
    chosen = [n.strip() for n in args.sweeps.split(",") if n.strip()] if args.sweeps else None
    if chosen is not None and sorted(set(chosen) - set(every)):
        p.error(f"--sweeps: unknown sweep(s) {sorted(set(chosen) - set(every))}: {folder} has {sorted(every)}")
    specs = every if chosen is None else {n: every[n] for n in chosen}
    print(f"campaign {args.what}: {len(specs)} sweeps from {folder} into {store}"
          + (f", archived in {_shown(kept)}" if kept else "") + (f", in the order {', '.join(chosen)}" if chosen else ""))
    # a campaign without an archive (coverage) is scaled by the full campaign's measured cost
    print_estimate(estimate(specs, store, args.cores, kept,
                            None if kept is not None else archive_dir("full") / "timing.csv"), args.cores)
    if args.estimate:
        return 0
    start = time.monotonic()
    try:
        counts = run_campaign(specs, store, args.cores, archive_root=kept, order=chosen)
    except engine.LiggghtsError as exc:
        print(f"campaign {args.what}: error: {exc} (or point $SEDTRANS_LIGGGHTS at one); nothing run or archived",
              file=sys.stderr)
        return 1
    failed = sum(c["failed"] for c in counts.values())
    print(f"campaign {args.what}: done in {(time.monotonic() - start) / 60:.1f} min, {failed} failed run(s)")
    if args.what == "coverage":
        return _print_coverage(store, table) or (1 if failed else 0)
    if not args.no_report:
        # the report reads the archive: what a fresh clone regenerates (an unfinished sweep is not in it)
        missing = [n for n in every if not (kept / n / "sweep.h5").exists()]
        retired = sorted(d.name for d in kept.iterdir() if (d / "sweep.h5").exists() and d.name not in every) \
            if kept.is_dir() else []
        if missing:
            print(f"report: not in the archive (not finished): {', '.join(missing)}")
        if retired:
            print(f"report: in the archive without a sweep file (reported; remove it if retired): {', '.join(retired)}")
        if len(missing) == len(every):
            print(f"report: none of the sweeps is in the archive {_shown(kept)}: no report")
            return 1
        out, figs = (output, figure_dir) if args.output else campaign_report_paths(kept, store)
        _report(kept, out, figs, notes_path(kept), reference, default_legacy(kept))
    return 1 if failed else 0


def campaign_report_paths(archive_root: Path, store: Path) -> tuple[Path, Path]:
    """Where a campaign writes its report (the markdown, the figures' folder): the repository's
    ``REPRODUCTION.md`` and ``reproduce/figures`` when its archive is the default store
    (:func:`sedtrans.paper.default_store`: the paper-size archive once complete), else
    ``REPRODUCTION.md`` and ``figures`` in the campaign's ``store``, so that a smoke run or a
    campaign under way never replaces the default store's report."""
    return report_paths() if _same_store(archive_root, paper.default_store()) else \
        report_paths(Path(store) / "REPRODUCTION.md")


def report_paths(output=None) -> tuple[Path, Path]:
    """A report's markdown and its figures' folder: ``output`` and ``figures/`` beside it, or
    by default the repository's ``REPRODUCTION.md`` and ``reproduce/figures``."""
    if output is None:
        return repo_root() / "REPRODUCTION.md", repo_root() / "reproduce" / "figures"
    return Path(output), Path(output).parent / "figures"


def _report(store: Path, output: Path, figure_dir: Path, notes: Path | None, reference: Path | None,
            legacy: Path | None = None) -> None:
    beside = [_shown(x) for x in (reference, legacy) if x is not None and not _same_store(x, store)]
    print(f"report: {write_report(store, output, figure_dir, notes, reference, legacy)} (figures in {figure_dir})"
          + (f", beside {' and '.join(beside)}" if beside else ""))


def _write_table(path: Path, rows: list[dict], columns, what: str, store=None) -> None:
    """``rows`` as CSV under a line saying ``what``, when, the code's commit and (with
    ``store``) the commits its runs were made at; floats to 5 digits."""
    import csv
    import datetime
    path.parent.mkdir(parents=True, exist_ok=True)
    commits = sorted({str(t.result(i).attrs.get("git_commit", ""))[:10] for t in paper.load(store).values()
                      for i in np.flatnonzero(t.finished)} - {""}) if store is not None else []
    with open(path, "w", newline="") as fh:
        fh.write(f"# {what}; made {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC by the code at "
                 f"{git_commit()[:10]}" + (f"; runs at {' '.join(commits) or 'unknown commits'}" if store is not None
                                           else "") + "\n")
        wr = csv.DictWriter(fh, fieldnames=columns, lineterminator="\n")
        wr.writeheader()
        for r in rows:
            wr.writerow({k: (f"{r[k]:.5g}" if isinstance(r[k], float) else r[k]) for k in columns})


def _write_coverage_csv(rows: list[dict], path: Path, store) -> None:
    _write_table(path, rows, COVERAGE_COLUMNS,
                 f"sedtrans.reproduce coverage: the {len(rows)} (scene, window) rows of {_shown(Path(store))}", store)


def _print_coverage(store: Path, table: Path | None = None) -> int:
    rows = write_coverage(store, Path(store) / "coverage.md", Path(store) / "coverage.png", table=table)
    print(Path(store, "coverage.md").read_text(), end="")
    print(f"coverage: {Path(store) / 'coverage.md'}, {Path(store) / 'coverage.png'}"
          + (f", {table}" if table is not None else "") + f" ({len(rows)} rows)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
