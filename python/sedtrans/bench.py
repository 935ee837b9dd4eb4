"""Benchmarks (``make bench``, ``make bench-quick``, ``sedtrans bench``): run time against the
error it costs.  Not part of ``make test``.

``python -m sedtrans.bench knobs [--quick]``
    For each reference scene (bed load s = 2, Θ = 0.3; saltation s = 2000, Θ = 0.1), a
    converged reference run (the landed numerics, long averaging; cached in
    ``bench/cache``, reused by the next invocation), then every numerical knob varied on its
    own from the defaults.  For each setting: the wall time of the transport run (the bed
    prepared before, and timed apart), and its difference from the reference in q_sat, in
    u(z) and in φ(z), each with the statistical uncertainty of both runs, so noise is never
    read as accuracy.  Writes ``bench/out/knobs-<size>.json``, a table, and ``bench/out/pareto-<size>.png``
    (wall time against total error, one curve per knob, the Pareto front marked).
``python -m sedtrans.bench cost``
    What the fix and the recording add to the wall time of the same deck (a settled bed).
``python -m sedtrans.bench engines old=PATH new=PATH``
    The deck of ``cost`` on two or more engines, alternating, in one invocation: loop time
    and the fix's own time of each, for timing a change against the previous build.
``python -m sedtrans.bench paired RUN_DIR... --variant NAME=JSON``
    Each variant (scene overrides) against its reference, continued for the same steps from
    the last state of each finished run, with a round-off null beside them: a scheme's
    effect on the flux to ~0.1%, where independent runs scatter by a few per cent.
``python -m sedtrans.bench scaling``
    Throughput (grain-steps per second) with and without the fix, wall time against the
    number of grains and the box length, on 1 and 2 ranks; ``bench/out/scaling.png``.
``python -m sedtrans.bench peer``
    Yade's HydroForceEngine example beside ours, per grain per contact time
    (:mod:`sedtrans.peer`).

Every subcommand gathers what ``bench/out`` holds into ``bench/results.json`` (one object,
a key per file).  Timings on a shared 2-core machine are noisy: every comparison is made within one
invocation, as ratios, with the absolute numbers beside them.
"""
from __future__ import annotations

import argparse
import dataclasses
import functools
import hashlib
import json
import math
import os
import re
import sys
import tempfile
import time
from pathlib import Path
from unittest import mock

import numpy as np

from . import analysis, decks, engine, integrity, rawio
from .bed import bed_recipe, prepare_bed
from .deckvalues import transport_values
from .paths import inputs_dir, liggghts_binary, repo_root
from .results import read_result
from .run import intervals, run_scene
from .scene import RunControl, Scene

__all__ = ["loop_times", "cost", "engines", "paired", "PAIRED_NULL", "REFERENCES", "knob_cases", "case_key", "code_fingerprint", "run_knobs",
           "scaling", "pareto_front"]

BENCH_DIR = repo_root() / "bench"


#: the fix's report of its own time (fix_rans_column.cpp, post_run)
_OWN_TIME = re.compile(r"fix rans/column own time: ([0-9.eE+-]+) s of ([0-9.eE+-]+) s")
#: and of its parts (the forces, samples in their own pass, solves, the fix's files)
_OWN_PARTS = re.compile(r"fix rans/column own time by part: forces ([0-9.eE+-]+) s .*?samples ([0-9.eE+-]+) s, "
                        r"solves ([0-9.eE+-]+) s, files ([0-9.eE+-]+) s")


def loop_times(log: Path) -> dict:
    """'Loop time' and the breakdown of a LIGGGHTS log: seconds spent in Pair, Neigh, Comm,
    Outpt and Other (LIGGGHTS counts the fixes, hence fix rans/column, in Other); the fix's
    own time, its share of the run, and its parts (``fix_parts``: forces, samples, solves,
    files, in s)."""
    text = Path(log).read_text()
    m = re.search(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", text)
    if not m:
        raise RuntimeError(f"{log}: no 'Loop time' line")
    out = {"loop": float(m.group(1)), "procs": int(m.group(2)), "steps": int(m.group(3)), "atoms": int(m.group(4))}
    for name in ("Pair", "Neigh", "Comm", "Outpt", "Other"):
        mm = re.search(rf"^{name}\s+time \(%\) = ([0-9.eE+-]+)", text, re.M)
        if mm:
            out[name.lower()] = float(mm.group(1))
    mm = re.search(r"Neighbor list builds = (\d+)", text)
    if mm:
        out["neighbor_builds"] = int(mm.group(1))
    mm = _OWN_TIME.search(text)
    if mm:  # the fix's own wall time, measured inside this run, and its share of it
        out["fix_own"] = float(mm.group(1))
        out["fix_own_share"] = float(mm.group(1)) / float(mm.group(2))
    mm = _OWN_PARTS.search(text)
    if mm:  # where the fix's own time went (s)
        out["fix_parts"] = dict(zip(("forces", "samples", "solves", "files"), map(float, mm.groups())))
    return out


# ---------------------------------------------------------------------------
# cost of the fix and of the recording

def _time_deck(scene: Scene, bed, steps: int, nprocs: int, directory: Path, restart: Path | None = None,
               **flags) -> dict:
    iv = intervals(scene, RunControl())
    vals = transport_values(scene, bed, iv, restart or bed.restart, steps)
    vals.update(flags)
    directory.mkdir(parents=True, exist_ok=True)
    decks.write_deck(directory / "transport.in", "transport.in", vals)
    engine.run_deck("transport.in", directory, nprocs=nprocs)
    return loop_times(directory / "log.liggghts")


def cost(scene: Scene | None = None, steps: int = 2000, nprocs: int = 1, repeats: int = 2) -> dict:
    """Wall time per step of the transport deck on a settled bed, with the fix and the
    recording, without the recording, and without either, alternating, best of ``repeats``;
    when the scene holds the fluid at the grains (``fluid_follow``, ``fluid_forces_every``),
    also without the hold (``every_step``: the fluid recomputed at every grain every step)."""
    scene = scene or Scene(density_ratio=2.0, shields=0.3)
    bed = prepare_bed(scene, nprocs=nprocs)
    variants = {"full": {}, "no_records": {"with_records": 0}, "bare": {"with_records": 0, "with_fluid": 0}}
    if scene.forces_every > 1:
        variants["every_step"] = {"with_records": 0, "fluid_forces": 1, "fluid_follow": 0.0}
    best: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(repeats):
            for name, flags in variants.items():
                t = _time_deck(scene, bed, steps, nprocs, Path(tmp) / f"{name}{rep}", **flags)
                if name not in best or t["loop"] < best[name]["loop"]:
                    best[name] = t
    per_step = {k: v["loop"] / steps for k, v in best.items()}
    own = best["no_records"].get("fix_own_share", math.nan)
    return {"grains": bed.info["n_mobile"], "steps": steps, "nprocs": nprocs, "per_step": per_step,
            "fix_and_records": per_step["full"] / per_step["bare"] - 1.0,
            "records": per_step["full"] / per_step["no_records"] - 1.0,
            "fix": per_step["no_records"] / per_step["bare"] - 1.0,
            # what the fix adds, measured inside the run (no run-to-run noise, no physics):
            # its own time T of the run's E, so the run without it would take E - T
            "fix_own_share": own, "fix_own": own / (1.0 - own) if own == own else math.nan,
            "every_step_own_share": best.get("every_step", {}).get("fix_own_share", math.nan),
            "breakdown": best}


def engines(binaries: dict, scene: Scene | None = None, steps: int = 2000, nprocs: int = 1,
            repeats: int = 3, cache: Path | None = None) -> dict:
    """The transport deck of :func:`cost` (records off) on each engine of ``binaries`` ({name:
    path}) in turn, ``repeats`` rounds alternating, on one settled bed: the loop time and the
    fix's own time of every run, and each engine's best, so that a change to the engine or
    the fix is timed against the previous build in one invocation."""
    scene = scene or Scene(density_ratio=2.0, shields=0.3)
    if len(binaries) < 1:
        raise ValueError("engines: give at least one NAME=PATH")
    for name, exe in binaries.items():
        path = Path(exe)
        if not (path.is_file() and os.access(path, os.X_OK)):
            raise ValueError(f"engines: {name} = {exe} is not an executable file")
    if repeats < 1 or steps < 1:
        raise ValueError(f"engines: repeats = {repeats} and steps = {steps} must be >= 1")
    bed = prepare_bed(scene, nprocs=nprocs, cache=cache)
    runs: dict = {name: [] for name in binaries}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(repeats):
            for name, exe in binaries.items():
                # the engine paths.liggghts_binary() gives, for this run only
                with mock.patch.dict(os.environ, {"SEDTRANS_LIGGGHTS": str(Path(exe).resolve())}):
                    runs[name].append(_time_deck(scene, bed, steps, nprocs, Path(tmp) / f"{name}{rep}",
                                                 with_records=0))
    best = {name: {"loop": min(t["loop"] for t in ts), "fix_own": min(t.get("fix_own", math.nan) for t in ts),
                   "fix_own_share": [t.get("fix_own_share", math.nan) for t in ts]}
            for name, ts in runs.items()}
    return {"scene": scene.to_dict(), "grains": bed.info["n_mobile"], "steps": steps, "nprocs": nprocs,
            "repeats": repeats, "binaries": {k: str(v) for k, v in binaries.items()}, "best": best, "runs": runs}


# ---------------------------------------------------------------------------
# paired short continuations: a scheme's effect on the flux below the runs' scatter

#: The null of a paired comparison: the reference's numerics perturbed at the 1e-9 level
#: only (the column's running average of the grains weighted 1/(1 + 1e-9) instead of 1 for
#: the latest block), i.e. the scatter chaos gives identical numerics.  Until the default
#: hold (2026-12-20) the null was fluid_follow = 1e-9 d (the machinery of fluid_follow,
#: round-off), which cannot be combined with a hold and would run every step.
PAIRED_NULL = {"fluid_window": 1.0 + 1e-9}


def paired(run_dirs, variants: dict, steps: int, nprocs: int = 1, cache: Path | None = None) -> dict:
    """Each variant ({name: scene overrides}) against its reference, all continued from the
    same states: the last state of each finished run in ``run_dirs``, ``steps`` steps with
    the run's own scene (the reference), with :data:`PAIRED_NULL` and with every variant.
    Per state and variant the relative difference of the mean flux sum V u (Eq. 29) over the
    window (the records after the first) from the reference's; per variant their mean over
    the states and its standard error.  Independent runs of a 200 d box scatter by ~3% over
    190 sqrt(d/g), where paired windows of 10 sqrt(d/g) resolve ~0.1% (README, "Holding the
    whole fluid force"); what they measure is the scheme's effect over the window (a slow
    drift of the bed would not show)."""
    from .run import _source_state  # the checks of --start-from: a finished run, its restart intact
    if steps < 2:
        raise ValueError(f"paired: steps = {steps} must be >= 2")
    if not run_dirs:
        raise ValueError("paired: give at least one run directory")
    names = {"null": PAIRED_NULL, **variants}
    if "reference" in names:
        raise ValueError("paired: 'reference' names the run's own scene, not a variant")
    states, per = [], {name: [] for name in names}
    with tempfile.TemporaryDirectory() as tmp:
        for k, run_dir in enumerate(run_dirs):
            ident = integrity.read_json(Path(run_dir) / "scene.json", "sedtrans run identity", ("scene",))
            reference = Scene.from_dict(ident["scene"])
            scenes = {}
            for name, overrides in {"reference": {}, **names}.items():  # every variant checked first
                try:
                    scenes[name] = dataclasses.replace(reference, **overrides)
                except TypeError as exc:
                    raise ValueError(f"paired: variant {name}: {exc}") from None
                scenes[name].validate()
            every = intervals(reference, RunControl()).timeseries
            if steps < 3 * every:
                raise ValueError(f"paired: steps = {steps} holds fewer than 3 records of the time series "
                                 f"(one every {every} steps)")
            restart, _, step = _source_state(reference, Path(run_dir))
            bed = prepare_bed(reference, nprocs=nprocs, cache=cache)
            flux = {}
            for name, scene in scenes.items():
                where = Path(tmp) / f"{k}_{name}"
                _time_deck(scene, bed, steps, nprocs, where, restart=restart)
                _, cols = rawio.read_ave_time_columns(where / "seg_timeseries.txt", ["c_sums[1]"])
                flux[name] = float(np.mean(cols["c_sums[1]"][1:]))
            states.append({"run": str(run_dir), "step": step, "flux": flux})
            for name in names:
                per[name].append(flux[name] / flux["reference"] - 1.0)
    out = {"steps": steps, "nprocs": nprocs, "states": states, "variants": {}}
    for name, x in per.items():
        x = np.asarray(x)
        err = float(np.std(x, ddof=1) / math.sqrt(len(x))) if len(x) > 1 else math.nan
        out["variants"][name] = {"overrides": names[name], "mean": float(np.mean(x)), "err": err, "n": len(x),
                                 "per_state": x.tolist()}
    return out


# ---------------------------------------------------------------------------
# knobs against a converged reference

#: The reference scenes: bed load and saltation well above threshold (paper Figs. 5, 7).
#: Saltation at Theta = 0.1: a planar bed at rest in air does not start moving at 0.05
#: (q = 7e-7 over 80 sqrt(d/g), 100 d box), at 0.1 it does (q ~ 0.09).
REFERENCES = {
    "bedload": {"scene": {"density_ratio": 2.0, "shields": 0.3}, "quick": {"length": 200.0},
                "paper": {"length": 1000.0}},
    "saltation": {"scene": {"density_ratio": 2000.0, "shields": 0.1}, "quick": {"length": 100.0},
                  "paper": {"length": 1000.0}},
}
#: The landed numerics (issue 9's "today"): what the reference and "all skips off" use.
LANDED = {"steps_per_contact": 50.0, "frozen_depth": None, "column_depth": 5.0, "fluid_update": 100,
          "fluid_sample": 10, "grid_fraction": None, "fluid_window": None, "neighbor_skin": 0.3,
          "fluid_forces_every": None, "fluid_follow": None, "fluid_hold": 1, "bed_unit": None}
#: The reference runs long, averaging after the transient: (min_transient, max_time) in
#: sqrt(d/g).  On the flat beds of layout 4 the paper-size bed-load flux is level from t ~ 50
#: (the overshoot and relaxation measured before were the thickness step of layout 3).
REFERENCE_TIME = {"quick": (150.0, 800.0), "paper": (150.0, 500.0)}
#: Every knob run averages to this relative error of q_sat (after the default transient).
CASE_ERROR = {"quick": 0.02, "paper": 0.01}
#: Each knob and the settings it takes, the others at the defaults.
KNOBS = {
    "steps_per_contact": [50.0, 35.0, 25.0, 20.0, 15.0],
    "frozen_depth": [None, 4.0, 3.0, 2.0],
    "column_depth": [5.0, 4.0, 3.0, 2.0],
    "fluid_update": [20, 100, 400],
    "fluid_window": [None, 4.0],
    "grid_fraction": [0.1, None, 0.5],
    "neighbor_skin": [0.3, 0.6, 1.0],
    "fluid_forces_every": [1, 5, 10, 25],
    "fluid_follow": [None, 1e-4, 1e-3, 1e-2],
    "fluid_hold": [1, 5, 10, None],  # None: the default hold (15 steps at s = 2, R_e = 10)
    "bed_unit": [None, 100.0],
    "bed_depth": [6.0, 10.0, 14.0],
    "nprocs": [1, 2],
    "target_error": [0.05, 0.03, 0.02, 0.01],
    "min_average_time": [0.0, 50.0, 150.0, 200.0, 250.0],
}
SCENE_KNOBS = {f.name for f in dataclasses.fields(Scene)}


def knob_cases(reference: str, size: str = "quick", defaults: dict | None = None, knobs: dict | None = None,
               window: tuple | None = None):
    """The runs of one reference scene: ("reference", scene, control) then one per knob
    setting, as (label, knob, value, scene, control)."""
    ref = REFERENCES[reference]
    base = Scene(**ref["scene"], **ref[size])
    ref_scene = dataclasses.replace(base, **LANDED)
    t0, t1 = window or REFERENCE_TIME[size]
    # fixed averaging over [t0, t1] (no error target: it would stop the reference early)
    control = RunControl(min_transient=t0, max_time=t1, average_time=t1 - t0, target_error=None)
    cases = [("reference", None, None, ref_scene, control)]
    default_scene = dataclasses.replace(base, **(defaults or {}))
    # with a window, every run averages over the same [t0, t1], so that differences are the
    # knobs' and not those of the slowly relaxing flux; else each averages to the target error
    default_control = control if window else RunControl(target_error=CASE_ERROR[size], max_time=1500.0)
    for knob, values in (knobs or KNOBS).items():
        for value in values:
            if knob in SCENE_KNOBS:
                kw = {knob: value}
                if knob == "fluid_update":
                    kw["fluid_sample"] = max(1, int(value) // 10)
                scene, ctrl = dataclasses.replace(default_scene, **kw), default_control
            else:
                kw = {knob: value}
                if knob == "target_error":  # the target alone, without the minimum averaging time
                    kw["min_average_time"] = 0.0
                scene, ctrl = default_scene, dataclasses.replace(default_control, **kw)
            cases.append((f"{knob}={value}", knob, value, scene, ctrl))
    return cases


def _profile_errors(run_dir: Path, key: str, t0: float, dt: float, block: float):
    """Time-averaged fluid profile ``key`` over [t0, end) and its standard error per node
    (blocking of the block means of the records), from a run's segment data."""
    files = sorted((run_dir / "segments").glob("*/data.npz"))
    steps, rows = [], []
    for f in files:
        with np.load(f) as npz:
            steps.append(npz["fl_steps"])
            rows.append(npz[f"fl_{key}"])
    steps, rows = np.concatenate(steps), np.concatenate(rows)
    steps = steps - steps[0]
    t = steps * dt
    keep = t >= t0 - 1e-9
    t, rows = t[keep], rows[keep]
    mean = rows.mean(axis=0)
    err = np.array([analysis.mean_and_error(t, rows[:, j], block)[1] for j in range(rows.shape[1])])
    return mean, err


def _measure(run_dir: Path, result_path: Path) -> dict:
    r = read_result(result_path)
    s, a = r.summary, r.attrs
    dt = a["timestep"]
    block = r.attrs["control.block_time"]
    out = {"q_sat": float(s["q_sat"]), "q_sat_err": float(s["q_sat_err"]), "t_steady": float(s["t_steady"]),
           "t_end": float(s["t_end"]), "z": r.profiles["z"].tolist()}
    for key in ("u", "phi"):
        mean, err = _profile_errors(run_dir, key, s["t_steady"], dt, block)
        out[key], out[f"{key}_err"] = mean.tolist(), err.tolist()
    return out


def _profile_difference(case: dict, ref: dict, key: str, zmin: float, zmax: float, scale: float):
    """RMS over [zmin, zmax] (from z = 0) of the difference of two time-averaged profiles,
    over ``scale``, and the same RMS of their combined statistical errors."""
    zc, zr = np.asarray(case["z"]), np.asarray(ref["z"])
    grid = np.linspace(zmin, zmax, 200)
    a = np.interp(grid, zc, case[key])
    b = np.interp(grid, zr, ref[key])
    ea = np.interp(grid, zc, case[f"{key}_err"])
    eb = np.interp(grid, zr, ref[f"{key}_err"])
    return (float(np.sqrt(np.mean((a - b) ** 2)) / scale), float(np.sqrt(np.mean(ea**2 + eb**2)) / scale))


@functools.lru_cache(maxsize=8)
def _file_digest(path: str, size: int, mtime_ns: int) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def code_fingerprint() -> str:
    """Hash of what makes a run's numbers and its wall time: the engine binary (the fix is
    compiled into it) and the decks a transport run is written from.  Part of the cache key
    of the bench runs, so that a changed engine or deck reruns them instead of reusing
    numbers, or timings, of another code.  The bed recipe (layout version, bed decks) is in
    it too: a bed made another way is another bed."""
    h = hashlib.sha256(bed_recipe().encode())
    for path in (liggghts_binary().resolve(), inputs_dir() / "transport.in", inputs_dir() / "contacts.in"):
        st = path.stat()
        h.update(_file_digest(str(path), st.st_size, st.st_mtime_ns).encode())
    return h.hexdigest()[:16]


def case_key(scene: Scene, control: RunControl) -> str:
    """Cache key of one bench run: its scene, its run control and the code (engine, decks)."""
    blob = json.dumps({"scene": scene.to_dict(), "control": control.to_dict(), "code": code_fingerprint()},
                      sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def _run_case(label: str, scene: Scene, control: RunControl, where: Path) -> dict:
    """One bench run, cached by scene, control and code (:func:`case_key`): wall time of the
    bed (if new) and of the transport run, and the measurements of :func:`_measure`."""
    out = where / case_key(scene, control)
    done = out / "bench.json"
    if done.exists():
        return json.loads(done.read_text())
    t = time.monotonic()
    prepare_bed(scene, settle_time=control.settle_time, nprocs=int(control.nprocs))
    bed_seconds = time.monotonic() - t
    t = time.monotonic()
    result = run_scene(scene, control, out / "run", progress=False)
    seconds = time.monotonic() - t
    record = {"label": label, "scene": scene.to_dict(), "control": control.to_dict(), "seconds": seconds,
              "bed_seconds": bed_seconds, **_measure(out / "run", result)}
    done.write_text(json.dumps(record))
    return record


def pareto_front(points):
    """Indices of the points (seconds, error) that no other point beats in both."""
    idx = []
    for i, (ti, ei) in enumerate(points):
        if not any((tj <= ti and ej <= ei) and (tj < ti or ej < ei) for j, (tj, ej) in enumerate(points)):
            idx.append(i)
    return idx


def run_knobs(size: str = "quick", references=("bedload", "saltation"), defaults: dict | None = None,
              out: Path | None = None, knobs: dict | None = None, tag: str = "", window: tuple | None = None) -> dict:
    """Run (or reuse) the reference and the knob cases; return and write the comparison."""
    out = Path(out or BENCH_DIR / "out")
    out.mkdir(parents=True, exist_ok=True)
    cache = BENCH_DIR / "cache" / size
    report = {}
    for name in references:
        cases = knob_cases(name, size, defaults, knobs, window)
        ref = None
        rows = []
        for label, knob, value, scene, control in cases:
            print(f"[bench] {name} {label} ...", flush=True)
            rec = _run_case(label, scene, control, cache)
            if ref is None:
                ref = rec
            zmax = 5.0 if scene.density_ratio < 10 else 60.0
            du, du_err = _profile_difference(rec, ref, "u", -2.0, zmax, math.sqrt(scene.shields * (scene.density_ratio - 1)))
            dphi, dphi_err = _profile_difference(rec, ref, "phi", -3.0, 3.0, 1.0)
            dq = rec["q_sat"] - ref["q_sat"]
            dq_err = math.hypot(rec["q_sat_err"], ref["q_sat_err"]) if knob is not None else rec["q_sat_err"]
            rows.append({"label": label, "knob": knob, "value": value, "seconds": rec["seconds"],
                         "bed_seconds": rec["bed_seconds"], "q_sat": rec["q_sat"], "q_sat_err": rec["q_sat_err"],
                         "dq": dq, "dq_err": dq_err, "du": du, "du_err": du_err, "dphi": dphi, "dphi_err": dphi_err,
                         "total_error": (abs(dq) + rec["q_sat_err"]) / ref["q_sat"],
                         "sqrt_d_over_g": rec["t_end"]})
            print(f"    {rows[-1]['seconds']:.0f} s, q_sat = {rec['q_sat']:.4g} +- {rec['q_sat_err']:.2g}, "
                  f"dq = {dq:+.3g} +- {dq_err:.2g}, du = {du:.2g} +- {du_err:.2g}", flush=True)
        report[name] = rows
    (out / f"knobs-{size}{tag}.json").write_text(json.dumps(report, indent=1))
    if out == BENCH_DIR / "out":
        collect()
    _knob_figure(report, out / f"pareto-{size}{tag}.png")
    return report


def _knob_figure(report: dict, path: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(report), figsize=(6 * len(report), 4.5), squeeze=False)
    for ax, (name, rows) in zip(axes[0], report.items()):
        knobs = sorted({r["knob"] for r in rows if r["knob"]})
        for knob in knobs:
            rr = [r for r in rows if r["knob"] == knob]
            ax.plot([r["seconds"] for r in rr], [r["total_error"] for r in rr], "o-", label=knob, ms=4)
        ref = rows[0]
        ax.plot([ref["seconds"]], [ref["total_error"]], "k*", ms=12, label="reference")
        pts = [(r["seconds"], r["total_error"]) for r in rows]
        front = sorted(pareto_front(pts), key=lambda i: pts[i][0])
        ax.plot([pts[i][0] for i in front], [pts[i][1] for i in front], "k--", lw=1, label="Pareto front")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time of the run (s)")
        ax.set_ylabel("(|q - q_ref| + error of q) / q_ref")
        ax.set_title(name)
        ax.legend(fontsize=7, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _print_knobs(report: dict) -> None:
    for name, rows in report.items():
        print(f"\n{name}: reference q_sat = {rows[0]['q_sat']:.4g} +- {rows[0]['q_sat_err']:.2g}")
        print(f"  {'setting':28s} {'seconds':>8s} {'q_sat':>8s} {'dq':>18s} {'du/u*':>16s} {'dphi':>16s} {'total':>7s}")
        for r in rows[1:]:
            print(f"  {r['label']:28s} {r['seconds']:8.0f} {r['q_sat']:8.4f} {r['dq']:+8.4f} +- {r['dq_err']:6.4f}"
                  f" {r['du']:7.4f} +- {r['du_err']:6.4f} {r['dphi']:7.4f} +- {r['dphi_err']:6.4f} {r['total_error']:7.3f}")


# ---------------------------------------------------------------------------
# scaling

def scaling(lengths=(50.0, 100.0, 200.0, 500.0, 1000.0), ranks=(1, 2), steps: int = 1000,
            out: Path | None = None) -> dict:
    """Wall time per step and throughput against box length (hence grains), with and
    without the fix, on 1 and 2 ranks, at the defaults."""
    out = Path(out or BENCH_DIR / "out")
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for length in lengths:
            scene = Scene(density_ratio=2.0, shields=0.3, length=length)
            bed = prepare_bed(scene)
            for np_ in ranks:
                for with_fluid in (1, 0):
                    t = _time_deck(scene, bed, steps, np_, Path(tmp) / f"L{length}_np{np_}_f{with_fluid}",
                                   with_fluid=with_fluid, with_records=with_fluid)
                    rows.append({"length": length, "grains": bed.info["n_mobile"], "nprocs": np_,
                                 "fix": bool(with_fluid), "per_step": t["loop"] / steps,
                                 "grain_steps_per_s": bed.info["n_mobile"] * steps / t["loop"]})
                    print(f"[scaling] L = {length:g}, {bed.info['n_mobile']} grains, {np_} rank(s), "
                          f"fix {'on ' if with_fluid else 'off'}: {rows[-1]['per_step'] * 1e3:.3f} ms/step, "
                          f"{rows[-1]['grain_steps_per_s']:.3g} grain-steps/s", flush=True)
    (out / "scaling.json").write_text(json.dumps(rows, indent=1))
    if out == BENCH_DIR / "out":
        collect()
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for np_ in ranks:
        for fix in (True, False):
            rr = [r for r in rows if r["nprocs"] == np_ and r["fix"] == fix]
            ax.loglog([r["grains"] for r in rr], [r["per_step"] for r in rr], "o-" if fix else "s--",
                      label=f"{np_} rank(s), fix {'on' if fix else 'off'}")
    ax.set_xlabel("grains")
    ax.set_ylabel("wall time per step (s)")
    ax.legend(frameon=False, fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "scaling.png", dpi=100)
    plt.close(fig)
    return {"rows": rows}


# ---------------------------------------------------------------------------
# the peer

def peer_comparison(grains: int = 3000, steps: int = 3000) -> dict:
    """Yade's HydroForceEngine example (:func:`sedtrans.peer.yade_timing`) and ours at the
    defaults on about as many mobile grains, one after the other, one process each; ours
    timed during transport (continuing a 40 sqrt(d/g) run of the bed-load reference scene),
    both put per grain per contact time and per grain per sqrt(d/g) by one formula."""
    from . import peer
    probe = Scene(density_ratio=2.0, shields=0.3, length=100.0)
    scene = dataclasses.replace(probe, length=float(round(100.0 * grains / probe.n_grains)))
    with tempfile.TemporaryDirectory() as tmp:
        control = RunControl(max_time=40.0, min_transient=10.0, average_time=30.0, segment_time=40.0,
                             target_error=None)
        run_scene(scene, control, Path(tmp) / "moving", progress=False)
        restart = sorted((Path(tmp) / "moving" / "segments").glob("*/segment.restart"))[-1]
        bed = prepare_bed(scene)
        t = _time_deck(scene, bed, steps, 1, Path(tmp) / "timed", restart=restart)
    ours = peer.ours_per_grain(t["loop"] / steps, bed.info["n_mobile"], scene.timestep, scene.contact_time)
    yade = peer.yade_timing(n_grains=grains)
    return {"ours": ours, "yade": yade, "ours_grains": bed.info["n_mobile"],
            "speedup": peer.speedup(ours, yade)}


def _save(name: str, record) -> None:
    """Write bench/out/NAME.json, then gather every bench/out/*.json into bench/results.json
    (one object, a key per file: cost, peer, scaling, knobs-paper, knobs-quick, ...)."""
    out = BENCH_DIR / "out"
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{name}.json").write_text(json.dumps(record, indent=1, default=str))
    collect()


def collect() -> Path:
    """bench/results.json from what bench/out holds (git-ignored, like bench/out)."""
    merged = {p.stem: json.loads(p.read_text()) for p in sorted((BENCH_DIR / "out").glob("*.json"))}
    path = BENCH_DIR / "results.json"
    path.write_text(json.dumps(merged, indent=1, default=str))
    return path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m sedtrans.bench")
    sub = p.add_subparsers(dest="what", required=True)
    c = sub.add_parser("cost", help="what the fix and the recording add to the wall time")
    c.add_argument("--steps", type=int, default=2000)
    c.add_argument("--np", type=int, default=1)
    c.add_argument("--repeats", type=int, default=2)
    k = sub.add_parser("knobs", help="each numerical knob against a converged reference")
    k.add_argument("--quick", action="store_true", help="smaller boxes (make bench-quick)")
    k.add_argument("--reference", action="append", choices=sorted(REFERENCES))
    k.add_argument("--defaults", help="JSON of scene values the knob runs start from")
    k.add_argument("--knobs", help="JSON {knob: [values]} instead of the full list")
    k.add_argument("--tag", default="", help="suffix of the output files")
    k.add_argument("--window", help="T0,T1: every run averages over [T0, T1] (sqrt(d/g))")
    e = sub.add_parser("engines", help="the cost deck on two or more engines, alternating")
    e.add_argument("binary", nargs="+", metavar="NAME=PATH", help="an engine to time, e.g. old=build/liggghts-old")
    e.add_argument("--steps", type=int, default=2000)
    e.add_argument("--np", type=int, default=1)
    e.add_argument("--repeats", type=int, default=3)
    e.add_argument("--density-ratio", type=float, default=2.0)
    e.add_argument("--shields", type=float, default=0.3)
    pp = sub.add_parser("paired", help="variants against the reference, continued from the same states")
    pp.add_argument("runs", nargs="+", metavar="RUN_DIR", help="finished runs: their last states, their scenes")
    pp.add_argument("--variant", action="append", default=[], metavar="NAME=JSON",
                    help='scene overrides, e.g. hold10=\'{"fluid_hold": 10}\'')
    pp.add_argument("--steps", type=int, default=4800, help="steps of each continuation")
    pp.add_argument("--np", type=int, default=1)
    s = sub.add_parser("scaling", help="wall time against grains and ranks")
    s.add_argument("--steps", type=int, default=1000)
    sub.add_parser("peer", help="Yade's HydroForceEngine beside ours")
    args = p.parse_args(argv)
    if args.what == "cost":
        r = cost(steps=args.steps, nprocs=args.np, repeats=args.repeats)
        ps = r["per_step"]
        print(f"settled bed of {r['grains']} grains, {r['steps']} steps on {r['nprocs']} rank(s), best of {args.repeats}:")
        print(f"  bare DEM:                 {ps['bare'] * 1e3:.3f} ms/step")
        print(f"  with the fix:             {ps['no_records'] * 1e3:.3f} ms/step  ({r['fix'] * 100:+.1f}%)")
        print(f"  with fix and recording:   {ps['full'] * 1e3:.3f} ms/step  ({r['fix_and_records'] * 100:+.1f}%)")
        print(f"  the fix's own time inside its run: {r['fix_own_share'] * 100:.1f}% of the run, i.e. "
              f"{r['fix_own'] * 100:+.1f}% on the same run without it (the rest of the difference is the "
              "physics: a moving surface)")
        parts = r["breakdown"]["no_records"].get("fix_parts")
        if parts:
            print("  its parts (s): " + ", ".join(f"{k} {v:.3f}" for k, v in parts.items())
                  + " (the forces with the samples their pass takes)")
        if "every_step" in ps:
            print(f"  the fix without its hold:  {ps['every_step'] * 1e3:.3f} ms/step, own time "
                  f"{r['every_step_own_share'] * 100:.1f}% of the run")
        _save("cost", r)
    elif args.what == "engines":
        pairs = [b.partition("=") for b in args.binary]
        bad = [b for b, (n, eq, path) in zip(args.binary, pairs) if not (n and eq and path)]
        if bad:
            p.error(f"engines: {bad[0]!r} is not NAME=PATH")
        try:
            r = engines({n: path for n, _, path in pairs},
                        Scene(density_ratio=args.density_ratio, shields=args.shields),
                        steps=args.steps, nprocs=args.np, repeats=args.repeats)
        except ValueError as exc:
            p.error(str(exc))
        print(f"settled bed of {r['grains']} grains, {r['steps']} steps on {r['nprocs']} rank(s), "
              f"{r['repeats']} rounds alternating (best loop time; the fix's own time and its share of each run):")
        for name, b in r["best"].items():
            shares = ", ".join(f"{x * 100:.1f}%" for x in b["fix_own_share"])
            print(f"  {name:12s} loop {b['loop']:.3f} s, fix own {b['fix_own']:.3f} s ({shares})")
        first = next(iter(r["best"].values()))
        for name, b in list(r["best"].items())[1:]:
            print(f"  {name} / {next(iter(r['best']))}: loop x{b['loop'] / first['loop']:.3f}, "
                  f"fix own x{b['fix_own'] / first['fix_own']:.3f}")
        _save("engines", r)
    elif args.what == "knobs":
        size = "quick" if args.quick else "paper"
        report = run_knobs(size, tuple(args.reference or REFERENCES),
                           json.loads(args.defaults) if args.defaults else None,
                           knobs=json.loads(args.knobs) if args.knobs else None, tag=args.tag,
                           window=tuple(float(x) for x in args.window.split(",")) if args.window else None)
        _print_knobs(report)
    elif args.what == "paired":
        variants = {}
        for item in args.variant:
            name, sep, text = item.partition("=")
            try:
                variants[name] = json.loads(text) if sep else None
            except json.JSONDecodeError:
                variants[name] = None
            if not name or not isinstance(variants[name], dict):
                p.error(f"paired: --variant {item!r} is not NAME=JSON of scene overrides")
        r = paired(args.runs, variants, args.steps, nprocs=args.np)
        for name, v in r["variants"].items():
            print(f"{name:12s} {100 * v['mean']:+.3f}% +- {100 * v['err']:.3f}% over {v['n']} states ({v['overrides']})")
        _save("paired", r)
    elif args.what == "scaling":
        scaling(steps=args.steps)
    elif args.what == "peer":
        r = peer_comparison()
        o, y, sp = r["ours"], r["yade"], r["speedup"]
        print(f"ours: {r['ours_grains']} grains, {o['wall_per_contact_time'] * 1e3:.2f} ms per t_c, "
              f"{o['wall_per_grain_per_contact_time'] * 1e6:.3g} us per grain per t_c")
        print(f"yade: {y['grains']} grains, {y['wall_per_contact_time'] * 1e3:.2f} ms per t_c, "
              f"{y['wall_per_grain_per_contact_time'] * 1e6:.3g} us per grain per t_c")
        print(f"ours faster by {sp['per_contact_time']:.2f}x per grain per t_c, "
              f"{sp['per_sqrt_d_over_g']:.2f}x per grain per sqrt(d/g)")
        _save("peer", r)
    return 0


if __name__ == "__main__":
    sys.exit(main())
