"""Benchmarks (``make bench``, ``make bench-quick``): run time against the error it costs.
Not part of ``make test``; it uses sedtrans's public API only.

``python tools/bench.py knobs [--quick]``
    For each reference scene (bed load s = 2, Θ = 0.3; saltation s = 2000, Θ = 0.1), a
    converged reference run (the landed numerics, long averaging; cached in
    ``bench/cache``, reused by the next invocation), then every numerical knob varied on its
    own from the defaults.  For each setting: the wall time of the transport run (the bed
    prepared before, and timed apart), and its difference from the reference in q_sat, in
    u(z) and in φ(z), each with the statistical uncertainty of both runs, so noise is never
    read as accuracy.  Table ``knobs-<size>``; figure ``bench/out/pareto-<size>.png`` (wall
    time against total error, one curve per knob, the Pareto front marked).
``python tools/bench.py cost``
    What the fix and the recording add to the wall time of the same deck (a settled bed).
``python tools/bench.py engines old=PATH new=PATH``
    The deck of ``cost`` on two or more engines, alternating, in one invocation: loop time
    and the fix's own time of each, for timing a change against the previous build.
``python tools/bench.py paired RUN_DIR... --variant NAME=JSON``
    Each variant (scene overrides) against its reference, continued for the same steps from
    the last state of each finished run, with a round-off null beside them: a scheme's
    effect on the flux to ~0.1%, where independent runs scatter by a few per cent.
``python tools/bench.py scaling``
    Throughput (grain-steps per second) with and without the fix, wall time against the
    number of grains and the box length, on 1 and 2 ranks; ``bench/out/scaling.png``.
``python tools/bench.py peer``
    Yade's HydroForceEngine example beside ours, per grain per contact time (``peer.py``).

Every subcommand writes two files under one name (``--name``, by default the subcommand's,
``knobs-<size>`` for the knobs): its whole record ``bench/out/<name>.json`` (git-ignored,
with the figures) and its table ``bench/results/<name>.json`` (committed, the data the
documentation's tables are rendered from; :func:`write_result` gives its schema).  Timings
on a shared 2-core machine are noisy: every comparison is made within one invocation, as
ratios, with the absolute numbers beside them.
"""
from __future__ import annotations

import argparse
import dataclasses
import datetime
import functools
import hashlib
import json
import math
import os
import platform
import re
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import peer
from sedtrans import analysis, decks, engine, integrity, rawio, schema
from sedtrans.bed import bed_recipe, prepare_bed
from sedtrans.deckvalues import transport_values
from sedtrans.paths import inputs_dir, liggghts_binary, repo_root
from sedtrans.results import git_commit, read_result
from sedtrans.run import intervals, run_scene, source_state
from sedtrans.numerics import Numerics
from sedtrans.scene import RunControl, Scene

__all__ = ["loop_times", "cost", "engines", "paired", "PAIRED_NULL", "REFERENCES", "knob_cases", "case_key",
           "code_fingerprint", "run_knobs", "scaling", "pareto_front", "peer_comparison", "write_result", "main"]

#: Where the benchmark keeps its files: out/ and cache/ (git-ignored), results/ (committed).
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
               liggghts: Path | None = None, **flags) -> dict:
    """The transport deck of ``scene`` for ``steps`` steps from ``restart`` (default: the
    settled bed), run by ``liggghts`` (default: sedtrans's engine); its :func:`loop_times`.
    ``flags``: further deck values (``with_records``, ``with_fluid``)."""
    iv = intervals(scene, RunControl())
    vals = transport_values(scene, bed, iv, restart or bed.restart, steps)
    vals.update(flags)
    directory.mkdir(parents=True, exist_ok=True)
    decks.write_deck(directory / "transport.in", "transport.in", vals)
    engine.run_deck("transport.in", directory, nprocs=nprocs, liggghts=liggghts)
    return loop_times(directory / "log.liggghts")


def cost(scene: Scene | None = None, steps: int = 2000, nprocs: int = 1, repeats: int = 2,
         cache: Path | None = None) -> dict:
    """Wall time per step of the transport deck on a settled bed, with the fix and the
    recording, without the recording, and without either, alternating, best of ``repeats``
    (default scene: the paper-size bed load, s = 2, Θ = 0.3; ``cache``: the bed cache)."""
    scene = scene or Scene(density_ratio=2.0, shields=0.3)
    bed = prepare_bed(scene, nprocs=nprocs, cache=cache)
    variants = {"full": {}, "no_records": {"with_records": 0}, "bare": {"with_records": 0, "with_fluid": 0}}
    best: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(repeats):
            for name, flags in variants.items():
                t = _time_deck(scene, bed, steps, nprocs, Path(tmp) / f"{name}{rep}", **flags)
                if name not in best or t["loop"] < best[name]["loop"]:
                    best[name] = t
    per_step = {k: v["loop"] / steps for k, v in best.items()}
    own = best["no_records"].get("fix_own_share", math.nan)
    return {"scene": scene.to_dict(), "grains": bed.info["n_mobile"], "steps": steps, "nprocs": nprocs,
            "repeats": repeats, "per_step": per_step,
            "fix_and_records": per_step["full"] / per_step["bare"] - 1.0,
            "records": per_step["full"] / per_step["no_records"] - 1.0,
            "fix": per_step["no_records"] / per_step["bare"] - 1.0,
            # what the fix adds, measured inside the run (no run-to-run noise, no physics):
            # its own time T of the run's E, so the run without it would take E - T
            "fix_own_share": own, "fix_own": own / (1.0 - own) if own == own else math.nan,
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
                runs[name].append(_time_deck(scene, bed, steps, nprocs, Path(tmp) / f"{name}{rep}",
                                             liggghts=Path(exe).resolve(), with_records=0))
    best = {name: {"loop": min(t["loop"] for t in ts), "fix_own": min(t.get("fix_own", math.nan) for t in ts),
                   "fix_own_share": [t.get("fix_own_share", math.nan) for t in ts]}
            for name, ts in runs.items()}
    return {"scene": scene.to_dict(), "grains": bed.info["n_mobile"], "steps": steps, "nprocs": nprocs,
            "repeats": repeats, "binaries": {k: str(v) for k, v in binaries.items()}, "best": best, "runs": runs}


# ---------------------------------------------------------------------------
# paired short continuations: a scheme's effect on the flux below the runs' scatter

#: The null of a paired comparison: the reference's numerics perturbed at the 1e-9 level
#: only (the column's running average of the grains weighted 1/(1 + 1e-9) instead of 1 for
#: the latest block), i.e. the scatter chaos gives identical numerics.
PAIRED_NULL = {"fluid_window": 1.0 + 1e-9}


def paired(run_dirs, variants: dict, steps: int, nprocs: int = 1, cache: Path | None = None) -> dict:
    """Each variant ({name: scene overrides}) against its reference, all continued from the
    same states: the last state of each finished run in ``run_dirs``, ``steps`` steps with
    the run's own scene (the reference), with :data:`PAIRED_NULL` and with every variant.
    Per state and variant the relative difference of the mean flux sum V u (Eq. 29) over the
    window (the records after the first) from the reference's; per variant their mean over
    the states and its standard error.  Independent runs of a 200 d box scatter by ~3% over
    190 sqrt(d/g), where paired windows of 10 sqrt(d/g) resolve ~0.1% (docs/accuracy.md,
    "The default hold"); what they measure is the scheme's effect over the window (a slow
    drift of the bed would not show)."""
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
                    scenes[name] = reference.replace(**overrides)
                except (TypeError, ValueError) as exc:  # a name no scene has, or a retired one
                    raise ValueError(f"paired: variant {name}: {exc}") from None
                scenes[name].validate()
            every = intervals(reference, RunControl()).timeseries
            if steps < 3 * every:
                raise ValueError(f"paired: steps = {steps} holds fewer than 3 records of the time series "
                                 f"(one every {every} steps)")
            # the checks of --start-from: a finished run, its restart intact
            restart, _, step = source_state(reference, Path(run_dir))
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
          "fluid_hold": 1, "bed_unit": None}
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
    "fluid_hold": [1, 5, 10, None],  # None: the default hold (15 steps at s = 2, R_e = 10)
    "bed_unit": [None, 100.0],
    "bed_depth": [6.0, 10.0, 14.0],
    "nprocs": [1, 2],
    "target_error": [0.05, 0.03, 0.02, 0.01],
    "min_average_time": [0.0, 50.0, 150.0, 200.0, 250.0],
}
#: The knobs that are scene values (flat names, :meth:`Scene.replace`): the numerical ones,
#: the fields of :class:`Numerics`, and the physical ones (bed_depth); the rest are
#: :class:`RunControl`'s (CONTROL_KNOBS); a knob in neither is refused by name.
SCENE_KNOBS = ({f.name for f in dataclasses.fields(Numerics)}
               | {f.name for f in dataclasses.fields(Scene) if f.name != "numerics"})
CONTROL_KNOBS = {f.name for f in dataclasses.fields(RunControl)}


def knob_cases(reference: str, size: str = "quick", defaults: dict | None = None, knobs: dict | None = None,
               window: tuple | None = None):
    """The runs of one reference scene: ("reference", scene, control) then one per knob
    setting, as (label, knob, value, scene, control)."""
    ref = REFERENCES[reference]
    base = Scene(**ref["scene"], **ref[size])
    ref_scene = base.replace(**LANDED)
    t0, t1 = window or REFERENCE_TIME[size]
    # fixed averaging over [t0, t1] (no error target: it would stop the reference early)
    control = RunControl(min_transient=t0, max_time=t1, average_time=t1 - t0, target_error=None)
    cases = [("reference", None, None, ref_scene, control)]
    default_scene = base.replace(**(defaults or {}))
    # with a window, every run averages over the same [t0, t1], so that differences are the
    # knobs' and not those of the slowly relaxing flux; else each averages to the target error
    default_control = control if window else RunControl(target_error=CASE_ERROR[size], max_time=1500.0)
    for knob, values in (knobs or KNOBS).items():
        for value in values:
            if knob in SCENE_KNOBS:
                kw = {knob: value}
                if knob == "fluid_update":
                    kw["fluid_sample"] = max(1, int(value) // 10)
                scene, ctrl = default_scene.replace(**kw), default_control
            elif knob in CONTROL_KNOBS:
                kw = {knob: value}
                if knob == "target_error":  # the target alone, without the minimum averaging time
                    kw["min_average_time"] = 0.0
                scene, ctrl = default_scene, dataclasses.replace(default_control, **kw)
            else:
                raise ValueError(f"knob {knob!r} is neither a scene value nor a RunControl field; known: "
                                 f"{', '.join(sorted(SCENE_KNOBS | CONTROL_KNOBS))}")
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
    """Run (or reuse) the reference and the knob cases; return the comparison, and draw
    its figure ``out/pareto-<size><tag>.png``."""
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
    without the fix, on 1 and 2 ranks, at the defaults; the figure ``out/scaling.png``."""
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
    return {"steps": steps, "rows": rows}


# ---------------------------------------------------------------------------
# the peer

def peer_comparison(grains: int = 3000, steps: int = 3000) -> dict:
    """Yade's HydroForceEngine example (:func:`peer.yade_timing`) and ours at the
    defaults on about as many mobile grains, one after the other, one process each; ours
    timed during transport (continuing a 40 sqrt(d/g) run of the bed-load reference scene),
    both put per grain per contact time and per grain per sqrt(d/g) by one formula."""
    probe = Scene(density_ratio=2.0, shields=0.3, length=100.0)
    scene = probe.replace(length=float(round(100.0 * grains / probe.n_grains)))
    with tempfile.TemporaryDirectory() as tmp:
        control = RunControl(max_time=40.0, min_transient=10.0, average_time=30.0, segment_time=40.0,
                             target_error=None)
        run_scene(scene, control, Path(tmp) / "moving", progress=False)
        restart, _, _ = source_state(scene, Path(tmp) / "moving")
        bed = prepare_bed(scene)
        t = _time_deck(scene, bed, steps, 1, Path(tmp) / "timed", restart=restart)
    ours = peer.ours_per_grain(t["loop"] / steps, bed.info["n_mobile"], scene.resolved.timestep, scene.contact_time)
    yade = peer.yade_timing(n_grains=grains)
    return {"ours": ours, "yade": yade, "ours_grains": bed.info["n_mobile"],
            "speedup": peer.speedup(ours, yade)}


# ---------------------------------------------------------------------------
# results as committed data

#: Where the tables go (committed): the data the documentation's tables are rendered from.
RESULTS_DIR = BENCH_DIR / "results"
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")


def machine() -> dict:
    """The machine a measurement ran on: ``cpu`` (the model name of /proc/cpuinfo, else
    what :mod:`platform` knows) and ``cores`` (logical CPUs)."""
    cpu = ""
    try:
        cpu = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                    if line.startswith("model name")), "")
    except OSError:
        pass
    return {"cpu": cpu or platform.processor() or platform.machine(), "cores": os.cpu_count() or 1}


def code_state() -> tuple[str, bool]:
    """The git commit of the checkout and whether its tracked files differ from it."""
    try:
        out = subprocess.run(["git", "-C", str(repo_root()), "status", "--porcelain", "--untracked-files=no"],
                             capture_output=True, text=True, timeout=10)
        dirty = out.returncode == 0 and bool(out.stdout.strip())
    except (OSError, subprocess.TimeoutExpired):
        dirty = False
    return git_commit(), dirty


def _cell(value, where: str):
    if isinstance(value, np.generic):
        value = value.item()
    if value is None or isinstance(value, (str, bool, int)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None  # strict JSON has no NaN: not measured
    raise ValueError(f"{where}: {value!r} is not a string, number, bool or None")


def write_result(name: str, title: str, columns, rows, notes: str = "", *, command: str, commit: str,
                 date: str | None = None, machine_info: dict | None = None, directory: Path | None = None) -> Path:
    """Write one benchmark table as ``<directory>/<name>.json`` (default ``bench/results``).

    Parameters
    ----------
    name : str
        The file's stem, letters, digits, ``.``, ``_`` and ``-`` (e.g. ``cost``, ``knobs-paper``).
    title : str
        What the table shows, in a line.
    columns : sequence
        One ``(name, unit, doc)`` per column: ``unit`` ``""`` for a label, ``"1"`` for a pure
        number, ``"%"`` for a percentage, else the unit (code units as in :mod:`sedtrans.schema`).
    rows : sequence of sequences
        One value per column: a string, number, bool or None (NaN and infinities, which strict
        JSON cannot hold, become None: not measured).
    notes : str
        What a reader needs beside the table: the scene, the steps, the caveats.
    command : str
        The command that produced it (e.g. ``tools/bench.py cost --steps 1000``).
    commit : str
        The git commit of the code measured.
    date, machine_info : optional
        Default today (ISO ``YYYY-MM-DD``) and :func:`machine`.

    Returns
    -------
    Path of the file, whose JSON object has the keys ``name``, ``title``, ``command``,
    ``commit``, ``date``, ``machine`` (``cpu``, ``cores``), ``columns`` (``name``, ``unit``,
    ``doc`` each), ``rows`` and ``notes``; written atomically, a column or a row per line.

    Raises
    ------
    ValueError
        A bad name, a column without its three strings or named twice, a row of another
        length than the columns, or a value JSON cannot hold; the message names it.
    """
    if not _NAME.match(name):
        raise ValueError(f"result name {name!r}: use letters, digits, '.', '_' and '-' only")
    cols = []
    for i, col in enumerate(columns):
        if len(col) != 3 or not all(isinstance(x, str) for x in col):
            raise ValueError(f"{name}: column {i} is {col!r}, not (name, unit, doc) strings")
        cols.append(dict(zip(("name", "unit", "doc"), col)))
    seen = [c["name"] for c in cols]
    twice = sorted({n for n in seen if seen.count(n) > 1})
    if twice:
        raise ValueError(f"{name}: column {twice[0]!r} is named twice")
    table = []
    for i, row in enumerate(rows):
        row = list(row)
        if len(row) != len(cols):
            raise ValueError(f"{name}: row {i} has {len(row)} values for {len(cols)} columns ({row!r})")
        table.append([_cell(v, f"{name}: row {i}, column {c['name']}") for v, c in zip(row, cols)])
    head = {"name": name, "title": title, "command": command, "commit": commit,
            "date": date or datetime.date.today().isoformat(), "machine": machine_info or machine()}

    def dump(x) -> str:
        return json.dumps(x, ensure_ascii=False)

    lines = [f" {dump(k)}: {dump(v)}" for k, v in head.items()]
    lines += [f' "{k}": [' + ",".join(f"\n  {dump(x)}" for x in items) + "\n ]" for k, items in
              (("columns", cols), ("rows", table))]
    text = "{\n" + ",\n".join([*lines, f' "notes": {dump(notes)}']) + "\n}\n"
    path = Path(directory or RESULTS_DIR) / f"{name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
    return path


def _pct(x):
    return None if x is None or not math.isfinite(x) else 100.0 * x


def _cost_table(r: dict) -> dict:
    ps, bare = r["per_step"], r["per_step"]["bare"]
    sc = r["scene"]
    rows = [[v, ps[v] * 1e3, _pct(ps[v] / bare - 1.0),
             _pct(r["breakdown"][v].get("fix_own_share", math.nan))] for v in ("bare", "no_records", "full")]
    return {"title": "What the fix and the recording add to the wall time of a transport run",
            "columns": [("variant", "", "bare: the DEM alone; no_records: with fix rans/column, nothing recorded; "
                                        "full: with the fix and the recording (a default run)"),
                        ("wall_per_step", "ms", "the best wall time per step over the repeats (loop time / steps)"),
                        ("added", "%", "the wall time added to the bare DEM's"),
                        ("fix_own_share", "%", "the fix's own wall time, timed inside the run, as a share of it")],
            "rows": rows,
            "notes": (f"A settled bed of {r['grains']} mobile grains (s = {sc['density_ratio']:g}, Theta = "
                      f"{sc['shields']:g}, a {sc['length']:g} d box, the rest at the defaults), {r['steps']} steps on "
                      f"{r['nprocs']} rank(s), best of {r['repeats']} alternating runs.  The fix's own time is "
                      f"{100 * r['fix_own']:.1f}% on the same run without it; the rest of the difference "
                      "from bare is the physics (grains moving under the flow).")}


def _knobs_table(report: dict, size: str, window) -> dict:
    q_unit = schema.field("q_sat").units
    rows = [[name, r["label"], r["seconds"], r["bed_seconds"], r["q_sat"], r["q_sat_err"], r["dq"], r["dq_err"],
             r["du"], r["du_err"], r["dphi"], r["dphi_err"], r["total_error"], r["sqrt_d_over_g"]]
            for name, rr in report.items() for r in rr]
    t0, t1 = window or REFERENCE_TIME[size]
    boxes = ", ".join(f"{n} {REFERENCES[n][size]['length']:g} d" for n in report)
    averaging = (f"every run averaged over [{t0:g}, {t1:g}] sqrt(d/g)" if window else
                 f"the reference averaged over [{t0:g}, {t1:g}] sqrt(d/g), each knob run to a relative error "
                 f"of q_sat of {CASE_ERROR[size]:g}")
    return {"title": f"Each numerical knob against a converged reference ({size} boxes)",
            "columns": [("reference", "", "the reference scene: bedload s = 2, Theta = 0.3; saltation s = 2000, "
                                          "Theta = 0.1"),
                        ("setting", "", "reference (the landed numerics), or knob=value with the rest at the defaults"),
                        ("wall", "s", "wall time of the transport run (the bed prepared before, timed apart)"),
                        ("bed_wall", "s", "wall time of preparing its bed (0 when the bed was cached)"),
                        ("q_sat", q_unit, "saturated flux (Eq. 29)"),
                        ("q_sat_err", q_unit, "its standard error (blocking)"),
                        ("dq", q_unit, "q_sat less the reference's"),
                        ("dq_err", q_unit, "the standard error of dq (both runs)"),
                        ("du", "1", "RMS difference of the mean u(z) from the reference's, over u_*, from -2 d to "
                                    "5 d (bed load) or 60 d (saltation) about the bed surface"),
                        ("du_err", "1", "the same RMS of the two profiles' standard errors"),
                        ("dphi", "1", "RMS difference of the mean phi(z) from -3 d to 3 d"),
                        ("dphi_err", "1", "the same RMS of the two profiles' standard errors"),
                        ("total_error", "1", "(|dq| + q_sat_err) / the reference's q_sat"),
                        ("t_end", "sqrt(d/g)", "simulated time of the run")],
            "rows": rows,
            "notes": (f"Boxes: {boxes}; {averaging}.  The reference's numerics: "
                      f"{json.dumps(LANDED, sort_keys=True)}.  Runs are cached in bench/cache/{size} under a key of "
                      "their scene, run control and code (engine binary, decks, bed recipe): a reused run keeps the "
                      "wall time it was measured with.")}


def _scaling_table(r: dict) -> dict:
    return {"title": "Wall time per step and throughput against the number of grains and ranks",
            "columns": [("length", "d", "box length (s = 2, Theta = 0.3, the rest at the defaults)"),
                        ("grains", "1", "mobile grains"), ("ranks", "1", "MPI ranks"),
                        ("fix", "", "true: with fix rans/column and the recording; false: the DEM alone"),
                        ("wall_per_step", "ms", "wall time per step (loop time / steps)"),
                        ("grain_steps_per_second", "1/s", "mobile grains x steps / wall time")],
            "rows": [[x["length"], x["grains"], x["nprocs"], x["fix"], x["per_step"] * 1e3, x["grain_steps_per_s"]]
                     for x in r["rows"]],
            "notes": f"{r['steps']} steps from each settled bed, one run per row."}


def _peer_table(r: dict) -> dict:
    o, y, sp = r["ours"], r["yade"], r["speedup"]

    def row(code, grains, x):
        return [code, grains, x["steps_per_contact"], x["wall_per_step"] * 1e3, x["wall_per_contact_time"] * 1e3,
                x["wall_per_grain_per_contact_time"] * 1e6, x["wall_per_grain_per_sqrt_d_over_g"] * 1e6]

    return {"title": "sedtrans beside Yade's HydroForceEngine example, per grain per contact time",
            "columns": [("code", "", "sedtrans at the defaults (s = 2, Theta = 0.3), or Yade's example"),
                        ("grains", "1", "mobile grains"), ("steps_per_contact", "1", "t_c / dt"),
                        ("wall_per_step", "ms", "mean wall time per step"),
                        ("wall_per_contact_time", "ms", "wall time per simulated contact time t_c"),
                        ("wall_per_grain_per_contact_time", "us", "the same per mobile grain"),
                        ("wall_per_grain_per_sqrt_d_over_g", "us", "wall time per mobile grain per sqrt(d/g)")],
            "rows": [row("sedtrans", r["ours_grains"], o), row(y["code"], y["grains"], y)],
            "notes": (f"One process each, one after the other.  sedtrans faster by {sp['per_contact_time']:.2f}x per "
                      f"grain per t_c and {sp['per_sqrt_d_over_g']:.2f}x per grain per sqrt(d/g).  Yade used "
                      f"{100 * y['cpu_share']:.0f}% of a core in its timed steps (load average {y['load_before']:.2f} "
                      f"before, {y['load_after']:.2f} after); its command: {y['command']}.")}


def _engines_table(r: dict) -> dict:
    first = next(iter(r["best"].values()))
    return {"title": "The cost deck timed on several engines, alternating",
            "columns": [("engine", "", "the name given on the command line"), ("path", "", "the binary"),
                        ("loop", "s", "best loop time"), ("fix_own", "s", "best own time of the fix"),
                        ("loop_ratio", "1", "loop time over the first engine's")],
            "rows": [[n, r["binaries"][n], b["loop"], b["fix_own"], b["loop"] / first["loop"]]
                     for n, b in r["best"].items()],
            "notes": (f"A settled bed of {r['grains']} grains, {r['steps']} steps on {r['nprocs']} rank(s), records off, "
                      f"{r['repeats']} rounds alternating.")}


def _paired_table(r: dict) -> dict:
    return {"title": "Scheme variants against their reference, continued from the same states",
            "columns": [("variant", "", "null: the reference perturbed at round-off; else the name given"),
                        ("overrides", "", "the scene values the variant changes (JSON)"),
                        ("flux_change", "%", "mean relative change of the mean flux over the states"),
                        ("flux_change_err", "%", "its standard error over the states"),
                        ("states", "1", "states continued")],
            "rows": [[n, json.dumps(v["overrides"], sort_keys=True), _pct(v["mean"]), _pct(v["err"]), v["n"]]
                     for n, v in r["variants"].items()],
            "notes": f"{r['steps']} steps from the last state of each of: {', '.join(s['run'] for s in r['states'])}."}


def _save(name: str, record, table: dict, provenance: dict) -> Path:
    """Write ``bench/out/NAME.json`` (the whole record, git-ignored) and the table
    ``bench/results/NAME.json`` (:func:`write_result`, committed); return the table's path."""
    out = BENCH_DIR / "out"
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{name}.json").write_text(json.dumps(record, indent=1, default=str))
    notes = table["notes"] + ("  Measured with uncommitted changes to the tracked files." if provenance["dirty"] else "")
    path = write_result(name, table["title"], table["columns"], table["rows"], notes,
                        command=provenance["command"], commit=provenance["commit"])
    print(f"[bench] {path.relative_to(repo_root()) if path.is_relative_to(repo_root()) else path}")
    return path


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    commit, dirty = code_state()  # the code measured: as it is when the measurement starts
    provenance = {"command": shlex.join(["tools/bench.py", *argv]), "commit": commit, "dirty": dirty}
    p = argparse.ArgumentParser(prog="tools/bench.py", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="what", required=True)

    def named(parser, default):
        parser.add_argument("--name", default=default, help=f"name of the result files (default {default})")
        return parser

    c = named(sub.add_parser("cost", help="what the fix and the recording add to the wall time"), "cost")
    c.add_argument("--steps", type=int, default=2000)
    c.add_argument("--np", type=int, default=1)
    c.add_argument("--repeats", type=int, default=2)
    k = sub.add_parser("knobs", help="each numerical knob against a converged reference")
    k.add_argument("--quick", action="store_true", help="smaller boxes (make bench-quick)")
    k.add_argument("--reference", action="append", choices=sorted(REFERENCES))
    k.add_argument("--defaults", help="JSON of scene values the knob runs start from")
    k.add_argument("--knobs", help="JSON {knob: [values]} instead of the full list")
    k.add_argument("--tag", default="", help="suffix of the result name knobs-<size>")
    k.add_argument("--window", help="T0,T1: every run averages over [T0, T1] (sqrt(d/g))")
    e = named(sub.add_parser("engines", help="the cost deck on two or more engines, alternating"), "engines")
    e.add_argument("binary", nargs="+", metavar="NAME=PATH", help="an engine to time, e.g. old=build/liggghts-old")
    e.add_argument("--steps", type=int, default=2000)
    e.add_argument("--np", type=int, default=1)
    e.add_argument("--repeats", type=int, default=3)
    e.add_argument("--density-ratio", type=float, default=2.0)
    e.add_argument("--shields", type=float, default=0.3)
    pp = named(sub.add_parser("paired", help="variants against the reference, continued from the same states"),
               "paired")
    pp.add_argument("runs", nargs="+", metavar="RUN_DIR", help="finished runs: their last states, their scenes")
    pp.add_argument("--variant", action="append", default=[], metavar="NAME=JSON",
                    help='scene overrides, e.g. hold10=\'{"fluid_hold": 10}\'')
    pp.add_argument("--steps", type=int, default=4800, help="steps of each continuation")
    pp.add_argument("--np", type=int, default=1)
    s = named(sub.add_parser("scaling", help="wall time against grains and ranks"), "scaling")
    s.add_argument("--steps", type=int, default=1000)
    named(sub.add_parser("peer", help="Yade's HydroForceEngine beside ours"), "peer")
    args = p.parse_args(argv)
    name = getattr(args, "name", None)
    if name is not None and not _NAME.match(name):
        p.error(f"--name {name!r}: use letters, digits, '.', '_' and '-' only")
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
        _save(name, r, _cost_table(r), provenance)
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
        for n, b in r["best"].items():
            shares = ", ".join(f"{x * 100:.1f}%" for x in b["fix_own_share"])
            print(f"  {n:12s} loop {b['loop']:.3f} s, fix own {b['fix_own']:.3f} s ({shares})")
        first = next(iter(r["best"].values()))
        for n, b in list(r["best"].items())[1:]:
            print(f"  {n} / {next(iter(r['best']))}: loop x{b['loop'] / first['loop']:.3f}, "
                  f"fix own x{b['fix_own'] / first['fix_own']:.3f}")
        _save(name, r, _engines_table(r), provenance)
    elif args.what == "knobs":
        size = "quick" if args.quick else "paper"
        window = tuple(float(x) for x in args.window.split(",")) if args.window else None
        report = run_knobs(size, tuple(args.reference or REFERENCES),
                           json.loads(args.defaults) if args.defaults else None,
                           knobs=json.loads(args.knobs) if args.knobs else None, tag=args.tag, window=window)
        _print_knobs(report)
        _save(f"knobs-{size}{args.tag}", report, _knobs_table(report, size, window), provenance)
    elif args.what == "paired":
        variants = {}
        for item in args.variant:
            vname, sep, text = item.partition("=")
            try:
                variants[vname] = json.loads(text) if sep else None
            except json.JSONDecodeError:
                variants[vname] = None
            if not vname or not isinstance(variants[vname], dict):
                p.error(f"paired: --variant {item!r} is not NAME=JSON of scene overrides")
        r = paired(args.runs, variants, args.steps, nprocs=args.np)
        for vname, v in r["variants"].items():
            print(f"{vname:12s} {100 * v['mean']:+.3f}% +- {100 * v['err']:.3f}% over {v['n']} states ({v['overrides']})")
        _save(name, r, _paired_table(r), provenance)
    elif args.what == "scaling":
        r = scaling(steps=args.steps)
        _save(name, r, _scaling_table(r), provenance)
    elif args.what == "peer":
        r = peer_comparison()
        o, y, sp = r["ours"], r["yade"], r["speedup"]
        print(f"ours: {r['ours_grains']} grains, {o['wall_per_contact_time'] * 1e3:.2f} ms per t_c, "
              f"{o['wall_per_grain_per_contact_time'] * 1e6:.3g} us per grain per t_c")
        print(f"yade: {y['grains']} grains, {y['wall_per_contact_time'] * 1e3:.2f} ms per t_c, "
              f"{y['wall_per_grain_per_contact_time'] * 1e6:.3g} us per grain per t_c")
        print(f"ours faster by {sp['per_contact_time']:.2f}x per grain per t_c, "
              f"{sp['per_sqrt_d_over_g']:.2f}x per grain per sqrt(d/g)")
        _save(name, r, _peer_table(r), provenance)
    return 0


if __name__ == "__main__":
    sys.exit(main())
