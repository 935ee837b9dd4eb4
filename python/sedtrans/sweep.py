"""Sweeps: a grid of scenes run concurrently within a core budget, resumable.

Each scene runs in ``OUT/scenes/<label>-<key>/`` (a normal run directory, see
:mod:`sedtrans.run`).  A scene with a ``result.h5`` is skipped; one that failed
or was interrupted is run again (it resumes from its last completed segment).
A failure is recorded in the scene's ``failed.json`` with the tail of its log
and does not stop the others.  After every scene the summary table
``OUT/sweep.h5`` (one row per scene) and ``OUT/sweep.csv`` are rewritten from
the result files, atomically, so a finished result is never lost.

A sweep may **walk** along one grid parameter (``[walk]`` table, ``--walk
shields:down``): the scenes that differ only in that parameter form a chain run in
order, each starting from the final state of the previous one (grains and fluid,
:func:`sedtrans.run.run_scene` ``start_from``) instead of a bed at rest; ``down``
starts at the largest value from rest (a moving state walking down towards the
threshold), ``up`` at the smallest, ``both`` runs the two chains, so hysteresis
shows.  A walk's scenes live in ``OUT/scenes/<label>-<key>-<branch>/``; chains run
concurrently, the scenes of one chain one after another.  A scene whose predecessor
has no result is recorded as failed (not run) and runs when the sweep is run again.

Scenes may be given in physical units (a ``preset`` and/or ``grain_diameter``,
densities, ``kinematic_viscosity``, ``gravity`` and ``shear_velocity`` or
``shields``, fixed or on the grid; see :mod:`sedtrans.physical`); each such scene
records them in its ``physical.json`` and result, and the table gains their
columns and the SI values of the summary.  :mod:`sedtrans.slurm` runs the same
sweep as one SLURM job per scene, into the same layout.
"""
from __future__ import annotations

import csv
import itertools
import json
import os
import sys
import threading
import tomllib
import traceback
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, fields, replace
from pathlib import Path

import h5py
import numpy as np

from . import physical
from . import identity, integrity, schema
from .engine import LiggghtsError, liggghts_path as engine_path
from .results import Result, atomic_h5
from .run import run_scene
from .scene import RunControl, Scene, SceneError

__all__ = ["SweepSpec", "Walk", "Entry", "WALK_DIRECTIONS", "load_spec", "parse_walk", "expand", "expand_physical",
           "entries", "chains", "scene_dir", "spec_record", "write_spec", "report_older_runs", "record_failure", "run_one",
           "run_sweep", "read_spec", "collect", "SUMMARY_COLUMNS"]

#: The walk directions: from the largest value down, from the smallest up, or both chains.
WALK_DIRECTIONS = ("down", "up", "both")

#: The summary columns of the sweep table: the result schema (sedtrans.schema).
SUMMARY_COLUMNS = tuple(schema.summary_names())


@dataclass(frozen=True)
class Walk:
    """A walk along the grid parameter ``parameter`` in ``direction`` (see the module docstring)."""

    parameter: str
    direction: str = "down"

    def to_dict(self) -> dict:
        return {"parameter": self.parameter, "direction": self.direction}


@dataclass
class SweepSpec:
    """Fixed scene values, the grid (lists of values per scene parameter), the run control,
    and optionally a walk along one grid parameter."""

    fixed: dict
    grid: dict
    control: RunControl
    walk: Walk | None = None


def parse_walk(text: str) -> dict:
    """``"shields:down"`` (or ``"shields"``, down) as the ``[walk]`` table."""
    name, _, direction = text.partition(":")
    return {"parameter": name.strip(), "direction": direction.strip() or "down"}


def _walk(table: dict, grid: dict) -> Walk | None:
    if not table:
        return None
    unknown = set(table) - {"parameter", "direction"}
    if unknown:
        raise SceneError(sorted(unknown)[0], table[sorted(unknown)[0]], "",
                         f"unknown key {sorted(unknown)[0]} in [walk]: it has parameter and direction")
    walk = Walk(str(table.get("parameter", "")), str(table.get("direction", "down")))
    if walk.direction not in WALK_DIRECTIONS:
        raise SceneError("walk", walk.direction, f"the direction must be one of {', '.join(WALK_DIRECTIONS)}")
    if walk.parameter not in grid or len(grid[walk.parameter]) < 2:
        raise SceneError("walk", walk.parameter, "", f"walk parameter {walk.parameter!r} must be a grid entry with "
                         f"at least two values (grid: {', '.join(grid) or 'empty'})")
    return walk


def load_spec(path: Path | None = None, grid: dict | None = None, fixed: dict | None = None,
              control: dict | None = None, walk: dict | None = None) -> SweepSpec:
    """A sweep from a TOML file (tables ``[scene]``, ``[grid]``, ``[control]``, ``[walk]``)
    and/or command-line values (which take precedence)."""
    data = {"scene": {}, "grid": {}, "control": {}, "walk": {}}
    if path is not None:
        with open(path, "rb") as fh:
            loaded = tomllib.load(fh)
        unknown = set(loaded) - set(data)
        if unknown:
            raise SceneError(sorted(unknown)[0], "table", "", f"unknown table [{sorted(unknown)[0]}] in {path}: "
                             "a sweep file has [scene], [grid], [control] and [walk]")
        for k in data:
            data[k].update(loaded.get(k, {}))
    data["grid"].update(grid or {})
    data["scene"].update(fixed or {})
    data["control"].update(control or {})
    data["walk"].update(walk or {})
    for name, values in data["grid"].items():
        if not isinstance(values, list) or not values:
            raise SceneError(name, values, "a grid entry must be a non-empty list of values")
    names = {f.name for f in fields(RunControl)}
    for k in data["control"]:
        if k not in names:
            raise SceneError.unknown(k, data["control"][k], names)
    ctrl = replace(RunControl(), **data["control"]).validate()
    return SweepSpec(fixed=data["scene"], grid=data["grid"], control=ctrl, walk=_walk(data["walk"], data["grid"]))


def expand_physical(spec: SweepSpec) -> list[tuple[Scene, physical.PhysicalScene | None]]:
    """All scenes of the grid (Cartesian product), validated, each with its physical
    scene (None for a scene given in code units)."""
    names = list(spec.grid)
    scenes = []
    for combo in itertools.product(*(spec.grid[n] for n in names)):
        scenes.append(physical.scene_from_values({**spec.fixed, **dict(zip(names, combo))}))
    if not scenes:
        raise SceneError("grid", spec.grid, "gives no scene")
    return scenes


def expand(spec: SweepSpec) -> list[Scene]:
    """All scenes of the grid (Cartesian product), validated."""
    return [scene for scene, _ in expand_physical(spec)]


def scene_dir(out: Path, scene: Scene, branch: str = "") -> Path:
    """``OUT/scenes/<label>-<key>``, with ``-<branch>`` for a scene of a walk."""
    return Path(out) / "scenes" / (f"{scene.label}-{scene.key()[:8]}" + (f"-{branch}" if branch else ""))


@dataclass(frozen=True)
class Entry:
    """One run of a sweep: its scene (and physical scene), the walk branch (``""`` outside a
    walk, else ``down`` or ``up``) and its place in its chain."""

    index: int
    scene: Scene
    phys: physical.PhysicalScene | None
    branch: str = ""
    chain: int = 0
    order: int = 0

    def directory(self, out: Path) -> Path:
        return scene_dir(out, self.scene, self.branch)


def chains(spec: SweepSpec) -> list[list[Entry]]:
    """The runs of a sweep as chains: one run per chain without a walk; with one, the scenes
    that differ only in the walk parameter, in walk order (both directions: two chains).
    The scenes of one chain must share their bed (a run starts from another's final state)."""
    pairs = expand_physical(spec)
    if spec.walk is None:
        return [[Entry(i, s, p, chain=i)] for i, (s, p) in enumerate(pairs)]
    names = list(spec.grid)
    w = names.index(spec.walk.parameter)
    groups: dict = {}
    for pair, combo in zip(pairs, itertools.product(*(spec.grid[n] for n in names))):
        key = tuple(v for j, v in enumerate(combo) if j != w)
        groups.setdefault(key, []).append((combo[w], pair))
    directions = ("down", "up") if spec.walk.direction == "both" else (spec.walk.direction,)
    out, index = [], 0
    for members in groups.values():
        members.sort(key=lambda m: m[0])
        beds = {s.bed_key() for _, (s, _p) in members}
        if len(beds) > 1:
            raise SceneError("walk", spec.walk.parameter, "", f"walk parameter {spec.walk.parameter!r} changes the "
                             "bed (grains, box, contacts or seed): a run can start only from a run on the same bed")
        for direction in directions:
            ordered = members[::-1] if direction == "down" else members
            chain = []
            for order, (_, (s, p)) in enumerate(ordered):
                chain.append(Entry(index, s, p, direction, len(out), order))
                index += 1
            out.append(chain)
    return out


def entries(spec: SweepSpec) -> list[Entry]:
    """Every run of a sweep, chain after chain (see :func:`chains`)."""
    return [e for chain in chains(spec) for e in chain]


class _Overall:
    """Overall progress: simulated time summed over the scenes (tqdm)."""

    def __init__(self, scenes, control: RunControl, enabled: bool):
        self.lock = threading.Lock()
        self.t = {i: 0.0 for i in range(len(scenes))}
        self.goal = {i: control.max_time for i in range(len(scenes))}
        self.bar = None
        if enabled:
            from tqdm import tqdm
            self.bar = tqdm(total=sum(self.goal.values()), desc=f"sweep of {len(scenes)} scenes", unit="t",
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| [{elapsed}<{remaining}] {postfix}",
                            file=sys.stderr)

    def update(self, i, t, goal, status=None):
        with self.lock:
            self.t[i], self.goal[i] = t, goal
            if self.bar is not None:
                self.bar.total = sum(self.goal.values())
                self.bar.n = min(sum(self.t.values()), self.bar.total)
                if status:
                    self.bar.set_postfix_str(status, refresh=False)
                self.bar.refresh()

    def close(self):
        if self.bar is not None:
            self.bar.close()


def spec_record(spec: SweepSpec) -> dict:
    """The spec as ``sweep.json`` holds it (JSON types: what :func:`read_spec` reads back)."""
    return json.loads(json.dumps({"fixed": spec.fixed, "grid": spec.grid, "control": spec.control.to_dict(),
                                  "walk": spec.walk.to_dict() if spec.walk else None}))


def write_spec(out: Path, spec: SweepSpec) -> None:
    """``OUT/sweep.json``: the spec, from which :func:`collect` expands the scenes again."""
    tmp = Path(out) / "sweep.json.tmp"
    tmp.write_text(json.dumps(spec_record(spec), indent=1))
    os.replace(tmp, Path(out) / "sweep.json")


def report_older_runs(out: Path, runs: list[Entry], file=None) -> list[Path]:
    """The scene directories under ``OUT/scenes`` made under another scene-identity schema
    (:func:`sedtrans.identity.schema_mismatch`), which no run of this sweep resumes: their
    scenes run again in directories of their new keys.  Said on stderr (one line) and returned."""
    planned = {e.directory(out) for e in runs}
    older = []
    for stored in sorted((Path(out) / "scenes").glob("*/scene.json")):
        try:
            record = json.loads(stored.read_text())
        except (OSError, ValueError):
            continue
        if stored.parent not in planned and identity.schema_mismatch(record):
            older.append(stored.parent)
    if older:
        print(f"sweep: {len(older)} scene director{'y' if len(older) == 1 else 'ies'} in {Path(out) / 'scenes'} "
              f"(e.g. {older[0].name}) {'was' if len(older) == 1 else 'were'} made under an older scene-identity "
              f"schema (this sedtrans uses {identity.SCHEMA_VERSION}) and {'is' if len(older) == 1 else 'are'} not "
              "resumed: their scenes run again in new directories", file=file or sys.stderr)
    return older


def record_failure(d: Path, scene: Scene, error: str, kind: str, log_tail: str) -> None:
    """``d/failed.json``: the scene, the error's first line(s), its type and the log's tail."""
    failure = {"scene": scene.to_dict(), "error": error, "type": kind, "log_tail": log_tail}
    tmp = Path(d) / "failed.json.tmp"
    tmp.write_text(json.dumps(failure, indent=1))
    os.replace(tmp, Path(d) / "failed.json")


def run_one(scene: Scene, control: RunControl, d: Path, *, cache: Path | None = None,
            phys: physical.PhysicalScene | None = None, on_progress=None, start_from: Path | None = None) -> bool:
    """Run one scene of a sweep in its directory ``d``; True when it finished.

    A failure of any kind is recorded in ``d/failed.json`` (see :func:`record_failure`)
    and returns False: one scene's failure must not stop the others.  A scene in
    physical units writes its ``physical.json`` first and its SI summary at the end.
    ``start_from``: the run directory whose final state this one starts from (a walk).
    """
    d = Path(d)
    d.mkdir(parents=True, exist_ok=True)
    (d / "failed.json").unlink(missing_ok=True)
    try:
        if phys is not None:
            physical.write_record(d, phys)
        run_scene(scene, control, d, progress=False, cache=cache, on_progress=on_progress, start_from=start_from)
        if phys is not None:
            physical.write_record(d, phys)
        return True
    except Exception as exc:  # one scene's failure must not stop the others
        tail = exc.log_tail if isinstance(exc, LiggghtsError) else traceback.format_exc(limit=5)
        record_failure(d, scene, str(exc).split("\n--- last lines")[0], type(exc).__name__, tail)
        return False


def run_sweep(spec: SweepSpec, out: Path, *, cores: int | None = None, progress: bool | None = None,
              cache: Path | None = None) -> dict:
    """Run every scene of ``spec`` into ``out``; return counts of done/failed/skipped.

    At most ``cores // control.nprocs`` runs go at once: independent scenes, or the
    chains of a walk (each chain's scenes one after another, see :func:`chains`).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    plan = chains(spec)
    runs = [e for chain in plan for e in chain]
    cores = cores or os.cpu_count() or 1
    workers = max(1, cores // int(spec.control.nprocs))
    if progress is None:
        progress = sys.stderr.isatty()
    write_spec(out, spec)
    report_older_runs(out, runs)
    finished = {e.index for e in runs if (e.directory(out) / "result.h5").exists()}
    if len(finished) < len(runs):
        # Before any run: a missing engine would otherwise fail every run of the sweep
        # (and of every walk after it) and leave a complete-looking table of failures.
        engine_path()
    counts = {"skipped": len(finished), "done": 0, "failed": 0}
    overall = _Overall(runs, spec.control, progress)
    for i in finished:
        overall.update(i, spec.control.max_time, spec.control.max_time)
    lock = threading.Lock()

    def settle(e: Entry, ok: bool) -> None:
        with lock:
            counts["done" if ok else "failed"] += 1
            overall.update(e.index, overall.goal[e.index], overall.goal[e.index],
                           status=f"done {counts['done']}, failed {counts['failed']}")
            collect(out, runs=runs)

    def one_chain(chain: list[Entry]) -> None:
        previous = None
        for e in chain:
            d = e.directory(out)
            if e.index in finished:
                previous = d
                continue
            if previous is not None and not (previous / "result.h5").exists():
                d.mkdir(parents=True, exist_ok=True)
                record_failure(d, e.scene, f"not run: the scene it starts from ({previous.name}) has no result",
                               "WalkInterrupted", "")
                settle(e, False)
                continue
            ok = run_one(e.scene, spec.control, d, cache=cache, phys=e.phys, start_from=previous,
                         on_progress=lambda t, goal, i=e.index: overall.update(i, t, goal))
            settle(e, ok)
            previous = d

    try:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            for fut in as_completed([pool.submit(one_chain, c) for c in plan]):
                fut.result()
    finally:
        overall.close()
    collect(out, runs=runs)
    return counts


def read_spec(out: Path) -> SweepSpec:
    """The spec of a sweep directory, from its ``sweep.json``."""
    spec = json.loads((Path(out) / "sweep.json").read_text())
    walk = spec.get("walk")
    return SweepSpec(spec["fixed"], spec["grid"], replace(RunControl(), **spec["control"]),
                     Walk(**walk) if walk else None)


def collect(out: Path, scenes: list[Scene] | None = None, *, runs: list[Entry] | None = None) -> Path:
    """Rewrite ``sweep.h5`` and ``sweep.csv`` from the scenes' result and failure files.

    One row per run: its scene parameters, the summary (code units), ``status``
    (``steady``, ``not_steady``, ``failed``, ``submitted`` for a SLURM job not yet
    finished, or ``pending``), ``error``, ``directory``; for scenes in physical units
    also ``physical.<name>`` (the inputs, SI) and ``si.<name>`` (the summary in SI,
    each with a ``units`` attribute in sweep.h5); for SLURM sweeps ``slurm_job``; for a
    walk ``branch`` (down, up), ``walk_order`` (place in its chain) and
    ``start_from_shields`` (Θ of the run it started from, NaN from rest).
    ``scenes`` (a sweep without a walk) or ``runs`` (:func:`entries`); default from
    ``OUT/sweep.json``.
    """
    out = Path(out)
    if runs is None:
        runs = [Entry(i, s, None) for i, s in enumerate(scenes)] if scenes is not None else entries(read_spec(out))
    walk = any(e.branch for e in runs)
    rows = []
    si_units = {}
    for e in runs:
        s = e.scene
        d = e.directory(out)
        row = s.to_dict()
        row.update({c: np.nan for c in SUMMARY_COLUMNS})
        if walk:
            row.update({"branch": e.branch, "walk_order": e.order, "start_from_shields": np.nan})
        row["directory"] = str(d.relative_to(out))
        row["error"] = ""
        job = json.loads((d / "slurm.json").read_text()) if (d / "slurm.json").exists() else None
        if (d / "result.h5").exists():
            r = Result(d / "result.h5")
            row.update({c: float(r.summary.get(c, np.nan)) for c in SUMMARY_COLUMNS})
            row["status"] = r.attrs.get("status", "done")
            if walk:
                row["start_from_shields"] = float(r.attrs.get("start_from_shields", np.nan))
        elif (d / "failed.json").exists():
            row["status"] = "failed"
            row["error"] = integrity.read_json(d / "failed.json", "sedtrans failure record", ("error",))["error"]
        else:
            row["status"] = "submitted" if job else "pending"
        if job:
            row["slurm_job"] = str(job["job_id"])
        if (d / "physical.json").exists():
            rec = json.loads((d / "physical.json").read_text())
            row.update({f"physical.{k}": v for k, v in rec["physical"].items()})
            for k, v in rec.get("summary_si", {}).items():
                row[f"si.{k}"] = v["value"]
                si_units[f"si.{k}"] = v["units"]
        rows.append(row)
    columns = list(dict.fromkeys(c for r in rows for c in r))  # union, in first-seen order
    for r in rows:
        for c in columns:
            r.setdefault(c, np.nan if c.startswith("si.") or c.startswith("physical.") else "")
    with atomic_h5(out / "sweep.h5") as f:
        for c in columns:
            vals = [r[c] for r in rows]
            if all(isinstance(v, (int, float, np.floating)) and not isinstance(v, bool) or v is None for v in vals):
                ds = f.create_dataset(c, data=np.array([np.nan if v is None else v for v in vals], dtype=float))
            else:
                ds = f.create_dataset(c, data=np.array([str(v) for v in vals], dtype=object),
                                      dtype=h5py.string_dtype())
            if c in si_units:
                ds.attrs["units"] = si_units[c]
            elif c.startswith("physical."):
                unit = physical.PHYSICAL_UNITS.get(c[9:])
                if unit:
                    ds.attrs["units"] = unit
        f.attrs["columns"] = columns
    tmp = out / "sweep.csv.tmp"
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, out / "sweep.csv")
    return out / "sweep.h5"
