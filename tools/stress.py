"""The stability map: small boxes, short runs, at the corners of parameter space.

``python tools/stress.py [run|table|list] [--out DIR] [--cores N] [--only NAME,...] [--docs DIR]``
(``make stress``: ``run --docs docs``) runs every case of :data:`CASES` into ``DIR/<case>/``
(default ``stress/out``, git-ignored), resumable (a case whose ``stress.json`` matches its
definition is not run again), then writes the table ``DIR/stress.csv`` and the map
``DIR/stress_map.png`` and, with ``--docs docs``, copies both to ``docs/`` (committed:
``docs/stress.csv`` is the map's data, ``docs/stress_map.png`` its picture).  It uses
sedtrans's public API only.

A case is the tiny scene of the tests, :data:`BASE`, with a few values changed (flat names,
:meth:`sedtrans.scene.Scene.from_dict`); every other value is the current default of
:class:`sedtrans.scene.Scene` and of its :class:`sedtrans.numerics.Numerics`, the numerics a
run uses read from ``scene.resolved``.  Each case is run
by :func:`sedtrans.run.run_scene` with the short :func:`control`, then continued from its
final state for a *probe* (:func:`run_probe`): the same transport deck, with records at
every fluid update, a dump of every grain (base included) a tenth of a contact time apart,
and the x force on all atoms averaged over every step (contacts cancel and gravity is
vertical, so it is what the fluid gave the grains: the exchange), added through the deck's
extension point ``extra_records`` (:func:`sedtrans.decks.render`).  A case the scene rules refuse is recorded as ``refused`` with the
reason; one whose run stops is ``failed`` with the engine's message (step, height,
quantity), its partial outputs kept.  What is measured, and the limits of each check, is
in :data:`CHECKS` and :func:`measure`.

Feedback oscillation is measured on the probe's fluid velocity u at fixed heights, at
every fluid solve: the *alternation* A = Σ (u_{k+1} - u_k)² / (2 Σ (u_k - ū)²) = 1 - ρ₁
(ρ₁ the lag-one autocorrelation; 0 for a slow signal, 1 for independent solves, 2 for a
solve-to-solve zig-zag).  The grains' own fluctuations are measured the same way on
Σ V u_x of the grains at the same steps (A_g).  The fluid is quasi-static (no ∂u/∂t in
Eqs. 15-19), so without a feedback mode u follows the grains and A_u ≈ A_g; the fluid
oscillates when A_u > 1 + 3/√N for N solves (successive solves anticorrelated beyond the
scatter of white noise) and A_u exceeds A_g by more than :data:`OSCILLATION_MARGIN`, with a
spread above :data:`QUIET_SPREAD` (a bed at rest has a u constant to round-off, whose
alternation means nothing).
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import hashlib
import json
import math
import os
import re
import shutil
import sys
import time
import traceback
import warnings
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from sedtrans import analysis, decks, engine, forcing, rawio, records, units
from sedtrans import scene as scene_module
from sedtrans.bed import prepare_bed
from sedtrans.deckvalues import fluid_extent, transport_values
from sedtrans.paths import repo_root
from sedtrans.results import read_result
from sedtrans.run import run_scene, source_state
from sedtrans.scene import RunControl, Scene, SceneError

__all__ = ["Case", "CASES", "QUICK_CASES", "BASE", "CHECKS", "control", "drag_relaxation_time", "run_case",
           "run_probe", "measure", "alternation", "max_overlap", "run_campaign", "write_table", "plot_map", "main"]

#: The tiny scene of the tests (s = 2, Θ = 0.3: bed load in water), ~90 grains in 12 d x 1 d.
BASE = {"density_ratio": 2.0, "shields": 0.3, "length": 12.0, "bed_depth": 6.0, "column_depth": 4.0}

#: An overlap of two grains (or of a grain and the floor) above this fraction of their
#: mean diameter counts as a failure: a resting bed overlaps by m g/k ~ 1e-3 d per grain
#: of depth, a collision at v by about v sqrt(m*/k) (0.01 d per sqrt(g d) at the paper's
#: k = 5000 mg/d); beyond a tenth of a diameter the contact law is far outside its range.
OVERLAP_LIMIT = 0.1
#: Θ = 0: the mean kinetic energy per mobile grain of the probe must stay below this
#: (m g d), ten times the level at which a bed counts as settled (sedtrans.bed.SETTLED_KE).
REST_KE = 1e-5
#: Feedback oscillation: A_u > 1 and A_u - A_g above this (see the module docstring).
OSCILLATION_MARGIN = 0.5
#: Relative spread of u below which the alternation is not evaluated (a still column).
QUIET_SPREAD = 1e-6
#: Momentum budget: |fluid_force_mismatch| within 3 of its errors plus this fraction of Θ.
BUDGET_TOLERANCE = 1e-3
#: Heights of the velocity probes above the bed surface (d): in the bed's top layer, in the
#: bed-load layer, and in the flow above it.
PROBE_HEIGHTS = (-0.5, 1.0, 5.0)
#: The probe lasts at least this (sqrt(d/g)) and at least PROBE_SOLVES fluid solves (at most PROBE_MAX).
PROBE_TIME, PROBE_SOLVES, PROBE_MAX = 6.0, 40, 40.0

#: The checks of the map, in its column order: name -> what fails it.
CHECKS = {
    "finite": "the run or probe stopped, or a profile or budget value is not finite",
    "budget": "τ^f + τ^p ≠ ρ_f u_*² beyond 1e-8 Θ at a node, or contact forces on mobile and fixed grains "
              "not opposite to 1e-8 Θ",
    "exchange": "what the grains received (every step of the probe) and what the column took differ on "
                "time average by more than 3 errors + 1e-3 Θ (exchange_mismatch)",
    "oscillation": "u at a probe height alternates from solve to solve beyond the grains' own alternation",
    "left_box": "a grain centre above the box top or the column top, off its plane (planar), or lost",
    "tunnel": "a mobile grain reaches the floor z = 0 under the fixed base (its bottom at or below it)",
    "overlap": f"two grains (or a grain and the floor) overlap by more than {OVERLAP_LIMIT:g} of their diameter",
    "at_rest": f"Θ = 0: mean kinetic energy per mobile grain above {REST_KE:g} m g d in the probe",
}


@dataclass(frozen=True)
class Case:
    """One corner: ``values`` change :data:`BASE`; ``fix_keywords`` (e.g. ``"dz 1.5 dzmax 1.5"``)
    are appended to the ``fix rans/column`` line (the deck's extension point
    ``extra_fix_keywords``), for what no scene parameter sets: such a case is run as a probe
    only, from the settled bed, for ``probe_time``."""

    name: str
    axis: str
    values: dict = field(default_factory=dict)
    fix_keywords: str = ""
    probe_time: float = 10.0
    run_time: float | None = None
    #: run with Scene.validate's time-step and hold rules lifted (:data:`LIFTED_RULES`):
    #: what the rules refuse
    unguarded: bool = False

    def scene(self) -> Scene:
        return Scene.from_dict({**BASE, **self.values})

    def key(self) -> str:
        # the resolved scene (Scene.key: every parameter, the defaults included), so that a
        # stored case is run again when a default it ran with changes
        blob = json.dumps({"values": self.values, "fix": self.fix_keywords, "probe": self.probe_time, "run_time": self.run_time,
                           "unguarded": self.unguarded, "scene": self.scene().key(),
                           "base": BASE, "version": _VERSION}, sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


#: Bumped when what a case measures changes (a stored case is then run again); 5: the row
#: records the hold (hold_time) instead of the retired held fluid (forces_time).
_VERSION = 5


#: The forcing cases' Θ changes end by this time (sqrt(d/g)): before the run's
#: ``min_transient`` (:func:`control`), so that its averaging window sees the end value.
FORCING_BY = 1.5


def _cases() -> list[Case]:
    c = []
    add = lambda name, axis, **kw: c.append(Case(name, axis, **kw))  # noqa: E731
    add("base", "defaults")
    # density ratio (Θ well above the threshold of each: water-like ~0.1, air-like ~0.01)
    for s, theta in ((1.1, 0.3), (1.5, 0.3), (20.0, 0.1), (200.0, 0.05), (2000.0, 0.05), (1e4, 0.05),
                     (1e4, 0.5)):
        add(f"s{s:g}_shields{theta:g}", "density_ratio", values={"density_ratio": s, "shields": theta})
    add("s1.1_Re0.5", "density_ratio", values={"density_ratio": 1.1, "reynolds": 0.5})
    add("s2000_shields0", "density_ratio", values={"density_ratio": 2000.0, "shields": 0.0})
    add("s1e4_shields0", "density_ratio", values={"density_ratio": 1e4, "shields": 0.0})
    # Shields number: still fluid, below, near and far above the threshold (~0.1 here)
    for theta in (0.0, 0.05, 0.12, 1.0, 3.0):
        add(f"shields{theta:g}", "shields", values={"shields": theta})
    # grain Reynolds number: viscous to fully rough
    for re_ in (0.5, 2.0, 100.0, 1000.0):
        add(f"Re{re_:g}", "reynolds", values={"reynolds": re_})
    add("shields0_Re0.5_s1.1", "reynolds", values={"shields": 0.0, "reynolds": 0.5, "density_ratio": 1.1})
    # polydispersity and geometry
    for p in (0.0, 0.4):
        add(f"poly{p:g}", "polydispersity", values={"polydispersity": p, "width": max(1.0, math.pi / 4 * (1 + p))})
    add("periodic", "geometry", values={"geometry": "periodic", "width": 2.4})
    add("periodic_poly0.4", "geometry", values={"geometry": "periodic", "width": 2.8, "polydispersity": 0.4})
    add("periodic_shields0", "geometry", values={"geometry": "periodic", "width": 2.4, "shields": 0.0})
    # fluid grid: very fine to coarser than a grain (the last through the fix keyword dz)
    for f in (0.02, 1.0):
        add(f"grid{f:g}", "grid", values={"grid_fraction": f})
    add("grid_dz1.5", "grid", fix_keywords="dz 1.5 dzmax 1.5")
    add("grid_dz0.5", "grid", fix_keywords="dz 0.5 dzmax 0.5")
    # fluid update interval and averaging window
    add("update1", "update", values={"fluid_update": 1, "fluid_sample": 1})
    add("update10", "update", values={"fluid_update": 10, "fluid_sample": 10})
    for n in (1000, 5000):
        add(f"update{n}", "update", values={"fluid_update": n})
    for w in (10.0, 100.0):
        add(f"window{w:g}", "window", values={"fluid_window": w})
    # the whole fluid force held (fix keyword hold): at the largest N the sample interval
    # allows, in bed load, in air and at Theta = 3; and 100 steps (0.43 t_d in bed load,
    # beyond Scene.validate's 0.1 t_d, within forward Euler's 2 t_d)
    add("hold10", "forcehold", values={"fluid_hold": 10})
    add("air_hold10", "forcehold", values={"density_ratio": 2000.0, "shields": 0.1, "fluid_hold": 10})
    add("air_hold1", "forcehold", values={"density_ratio": 2000.0, "shields": 0.1, "fluid_hold": 1})  # its twin, no hold
    add("shields3_hold10", "forcehold", values={"shields": 3.0, "fluid_hold": 10})
    add("hold100_unguarded", "forcehold", values={"fluid_hold": 100, "fluid_sample": 100,
                                                  "fluid_update": 900}, unguarded=True)
    # time step up to the DEM limit (Scene.validate: at least 10 steps per contact)
    for n in (10.0, 20.0):
        add(f"steps_per_contact{n:g}", "timestep", values={"steps_per_contact": n})
    add("steps_per_contact5", "timestep", values={"steps_per_contact": 5.0})
    # the hardest corners: light grains in a viscous fluid relax in ~0.1 sqrt(d/g)
    light = {"density_ratio": 1.1, "reynolds": 0.5}
    add("light_update1000", "combined", values={**light, "fluid_update": 1000})
    add("light_window100", "combined", values={**light, "fluid_window": 100.0})
    add("light_steps10", "combined", values={**light, "steps_per_contact": 10.0})
    # what the exchange mismatch of the far corners depends on: sampling and solve interval
    for base_name, v in (("Re0.5", {"reynolds": 0.5}), ("shields3", {"shields": 3.0})):
        add(f"{base_name}_sample1", "exchange", values={**v, "fluid_sample": 1})
        add(f"{base_name}_update10", "exchange", values={**v, "fluid_update": 10})
        add(f"{base_name}_long", "exchange", values=v, run_time=48.0)
    # beyond the mapped range
    add("s1.01", "outside", values={"density_ratio": 1.01})
    add("Re0.1", "outside", values={"reynolds": 0.1})
    add("shields10", "outside", values={"shields": 10.0})
    add("window100_long", "window", values={"fluid_window": 100.0}, run_time=48.0)
    add("air_update1000", "combined", values={"density_ratio": 2000.0, "shields": 0.05, "fluid_update": 1000})
    add("fast_knobs", "combined", values={"steps_per_contact": 10.0, "fluid_update": 1000})
    add("frozen2", "combined", values={"frozen_depth": 2.0})
    add("shields3_s1.1_Re1000", "combined", values={"shields": 3.0, "density_ratio": 1.1, "reynolds": 1000.0})
    # unsteady forcing (sedtrans.forcing, the fix's schedule): sudden changes of u_* at
    # t = FORCING_BY - 0.5, over before the run's steadiness test and averaging start
    at = FORCING_BY - 0.5
    add("step_up", "forcing", values={"forcing": f"step {at:g} 1.0"})
    add("ramp_fast_up", "forcing", values={"forcing": f"ramp {at:g} {FORCING_BY:g} 1.0"})
    add("step_to_rest", "forcing", values={"forcing": f"step {at:g} 0"})
    add("air_step_up", "forcing", values={"density_ratio": 2000.0, "shields": 0.05, "forcing": f"step {at:g} 0.5"})
    add("air_shields0.5", "forcing", values={"density_ratio": 2000.0, "shields": 0.5})  # its steady twin
    add("step_up_Re0.5_s1.1", "forcing", values={"density_ratio": 1.1, "reynolds": 0.5,
                                                  "forcing": f"step {at:g} 1.0"})
    # turbulent fluctuations (the fix's keyword fluctuations, rans_column_fluct.h): at the
    # model's constants, three times them (a probe: the constants are fix keywords), in air,
    # for light grains in a viscous fluid, in a periodic 3D box (with the spanwise part), and
    # with the fluid force evaluated every step; and suspension (Theta = 1 at s = 2: the
    # Rouse number 0.86) under the lid that keeps it in the box
    fl = {"fluctuations": True, "fluctuation_seed": 7}
    add("fluct", "fluctuations", values=fl)
    add("fluct_strong", "fluctuations", values=fl, fix_keywords="sigma_x 6.9 sigma_z 3.81")
    add("air_fluct", "fluctuations", values={**fl, "density_ratio": 2000.0, "shields": 0.05})
    add("light_fluct", "fluctuations", values={**fl, "density_ratio": 1.1, "reynolds": 0.5})
    add("periodic_fluct", "fluctuations", values={**fl, "geometry": "periodic", "width": 2.4})
    add("fluct_hold1", "fluctuations", values={**fl, "fluid_hold": 1})
    add("suspension_lid", "fluctuations", values={**fl, "shields": 1.0, "lid": True})
    return c


CASES = _cases()
#: The short campaign of the tests (tests/test_stress.py): a handful of the hardest corners.
QUICK_CASES = ("base", "shields0", "s10000_shields0.05", "Re0.5_update10", "update5000", "grid_dz1.5",
               "light_update1000", "hold100_unguarded")
#: The rules of sedtrans.scene an ``unguarded`` case runs without (module constants, lifted
#: for its run alone): the time step and the hold against the drag relaxation time.
LIFTED_RULES = ("HOLD_FRACTION", "FORCE_HOLD_FRACTION")


def control(scene: Scene | None = None, run_time: float | None = None) -> RunControl:
    """The short run of a case: 12 sqrt(d/g), averaged over the last half (fixed length, no
    error target; ``run_time`` instead of 12), recording intervals as in the tests' tiny runs; with fluid solves more
    than 0.2 sqrt(d/g) apart, 60 solves (the time series is recorded on solves, and the
    exchange's error needs blocks of several records)."""
    solve = scene.resolved.timestep * scene.resolved.update_every if scene is not None else 0.0
    length = max(run_time or 12.0, 60.0 * solve)
    return replace(RunControl(), max_time=length, average_time=length / 2, min_transient=2.0,
                   segment_time=max(4.0, 10 * solve), block_time=max(0.5, 4 * solve), snapshot_interval=1.0,
                   profile_interval=max(0.5, solve), target_error=None, nprocs=1)


def drag_relaxation_time(scene: Scene) -> float:
    """The shortest drag relaxation time of the scene's grains (sqrt(d/g)):
    :attr:`Scene.drag_relaxation_time`, the one validation uses."""
    return scene.drag_relaxation_time


# ---------------------------------------------------------------------------
# the probe: the transport deck continued, with records at every solve

def _probe_records(dump_every: int, nodes: list[int] | None) -> str:
    """The probe's records, included by the transport deck before its ``run`` (extension
    point ``extra_records``): a dump of every grain (base included), the x force on all
    atoms averaged over every step of each solve interval, and u at the given fluid nodes
    every solve."""
    lines = [f"dump            stress_probe all custom {dump_every} probe.dump id type radius x y z vx vy vz",
             "dump_modify     stress_probe sort id",
             # contacts cancel, gravity is vertical: the fluid force the grains received (plus
             # the floor's, nil unless a grain reaches z = 0)
             "compute         stress_fx all reduce sum fx",
             "fix             stress_fx all ave/time 1 ${fluid_update} ${fluid_update} c_stress_fx "
             "file probe_fx.txt format %.17g"]
    if nodes:
        for j, k in enumerate(nodes):
            lines.append(f"variable        stress_u{j} equal f_fluid[{k + 1}][2]")
        cols = " ".join(f"v_stress_u{j}" for j in range(len(nodes)))
        lines.append(f"fix             stress_u grains ave/time ${{fluid_update}} 1 ${{fluid_update}} {cols} "
                     "file probe_u.txt format %.17g")
    return "\n".join(lines) + "\n"


def run_probe(scene: Scene, bed, restart: Path, directory: Path, probe_time: float, *, surface: float,
              nodes: list[int] | None = None, fix_keywords: str = "") -> dict:
    """Continue ``restart`` for ``probe_time`` (rounded up to whole fluid solves, at least
    :data:`PROBE_SOLVES`, at most :data:`PROBE_MAX`) in ``directory``; return the probe's
    raw records: ``frames`` (the dump), ``u`` (steps, u at ``nodes`` per solve: from the
    profile file when ``nodes`` is None), ``ts`` (steps, the time series), ``fluid`` (the
    profiles), ``seconds``."""
    directory.mkdir(parents=True, exist_ok=True)
    dt, update = scene.resolved.timestep, scene.resolved.update_every
    solves = min(max(PROBE_SOLVES, math.ceil(probe_time / (dt * update))), max(1, int(PROBE_MAX / (dt * update))))
    steps = solves * update
    profile_every = update if nodes is None else steps
    iv = records.Intervals(dt, update, profile_every, steps, steps)
    values = transport_values(scene, bed, iv, restart, steps, surface)
    values.update(restart_out="probe.restart", prefix="probe_")
    dump_every = max(1, int(round(scene.numerics.steps_per_contact / 10)))
    (directory / "probe_records.in").write_text(_probe_records(dump_every, nodes))
    decks.write_deck(directory / "probe.in", "transport.in", values, "sedtrans stress probe",
                     records="probe_records.in", fix_keywords=fix_keywords.split())
    t0 = time.monotonic()
    engine.run_deck("probe.in", directory)
    seconds = time.monotonic() - t0
    fl_steps, _, fluid = rawio.read_fluid_profiles(directory / "probe_fluid.txt")
    if nodes is None:
        u = (fl_steps, fluid["u"])
    else:
        u_steps, u_vals = rawio.read_ave_time(directory / "probe_u.txt")
        u = (u_steps, u_vals)
    ts_cols = records.timeseries_columns()
    ts_steps, ts = rawio.read_ave_time_columns(directory / "probe_timeseries.txt", [q.deck for q in ts_cols])
    bu_steps, bu = rawio.read_ave_time_columns(directory / "probe_budget.txt", [q.deck for q in records.BUDGET])
    fx_steps, fx = rawio.read_ave_time(directory / "probe_fx.txt")
    frames = _read_probe_dump(directory / "probe.dump")
    (directory / "probe.restart").unlink(missing_ok=True)
    (directory / "probe.dump").unlink(missing_ok=True)  # large; what it shows is in stress.json
    return {"frames": frames, "u": u, "ts": (ts_steps, {q.name: ts[q.deck] for q in ts_cols}),
            "budget": (bu_steps, {q.name: bu[q.deck] for q in records.BUDGET}),
            "applied": (fx_steps, np.asarray(fx, float).reshape(len(fx_steps))),
            "fluid": (fl_steps, fluid), "seconds": seconds, "steps": steps}


def _read_probe_dump(path: Path) -> dict:
    """The probe's dump as arrays (frames, atoms) per column, ``step`` per frame; every
    frame must list the same atoms (a lost grain is reported by the caller)."""
    lines = path.read_text().splitlines()
    steps, blocks, i, names = [], [], 0, None
    while i + 9 <= len(lines) and lines[i] == "ITEM: TIMESTEP":
        n = int(lines[i + 3])
        names = lines[i + 8].split()[2:]
        rows = lines[i + 9:i + 9 + n]
        if len(rows) < n:
            break
        steps.append(int(lines[i + 1]))
        blocks.append(np.array(" ".join(rows).split(), float).reshape(n, len(names)))
        i += 9 + n
    counts = {len(b) for b in blocks}
    out = {"step": np.array(steps), "counts": np.array([len(b) for b in blocks])}
    if len(counts) == 1:
        a = np.stack(blocks)
        out.update({name: a[:, :, j] for j, name in enumerate(names)})
    return out


# ---------------------------------------------------------------------------
# measures

def alternation(x) -> float:
    """A = Σ (x_{k+1} - x_k)² / (2 Σ (x_k - x̄)²) = 1 - ρ₁: 0 for a slow series, 1 for
    independent values, 2 for a zig-zag (NaN for fewer than 4 values or a constant series)."""
    x = np.asarray(x, float)
    if len(x) < 4:
        return math.nan
    var = np.sum((x - x.mean()) ** 2)
    return float(np.sum(np.diff(x) ** 2) / (2.0 * var)) if var > 0 else math.nan


def max_overlap(frames: dict, length: float, width: float, periodic_y: bool) -> tuple[float, float]:
    """Largest overlap over the frames, as a fraction of the mean diameter of the pair:
    (between grains, of a mobile grain with the floor z = 0).  Periodic in x (and y)."""
    from scipy.spatial import cKDTree

    worst_pair, worst_floor = 0.0, 0.0
    r_all = frames["radius"]
    for f in range(len(frames["step"])):
        x, y, z, r = frames["x"][f] % length, frames["y"][f], frames["z"][f], r_all[f]
        mobile = frames["type"][f] != 2
        worst_floor = max(worst_floor, float(np.max(np.where(mobile, (r - z) / (2 * r), 0.0))))
        zlo = float(np.min(z)) - 1.0
        zs = z - zlo
        box = [length, width if periodic_y else float(np.max(y)) + 10.0, float(np.max(zs)) + 10.0]
        pts = np.column_stack([x, (y % width) if periodic_y else y, zs])
        tree = cKDTree(pts, boxsize=box)
        pairs = tree.query_pairs(2.0 * float(np.max(r)), output_type="ndarray")
        if len(pairs) == 0:
            continue
        i, j = pairs[:, 0], pairs[:, 1]
        d = pts[i] - pts[j]
        for k in (0, 1):
            if k == 0 or periodic_y:
                d[:, k] -= box[k] * np.round(d[:, k] / box[k])
        dist = np.sqrt(np.sum(d * d, axis=1))
        ov = (r[i] + r[j] - dist) / (r[i] + r[j])
        both_fixed = (frames["type"][f][i] == 2) & (frames["type"][f][j] == 2)
        ov = ov[~both_fixed]
        if len(ov):
            worst_pair = max(worst_pair, float(ov.max()))
    return worst_pair, worst_floor


def _probe_nodes(z: np.ndarray, surface: float) -> list[int]:
    return [int(np.argmin(np.abs(z - (surface + h)))) for h in PROBE_HEIGHTS]


def measure(scene: Scene, bed, result, probe: dict) -> dict:
    """The checks of one case from its result (``None`` for a probe-only case) and probe."""
    m: dict = {}
    theta = _shields_span(scene)[0]
    n_mobile = bed.info["n_mobile"]
    grain_mass = units.GRAIN_DENSITY
    if result is not None:
        s = result.summary
        p = result.profiles
        for k in ("fluid_force_grains", "fluid_force_column", "fluid_force_mismatch", "fluid_force_mismatch_err",
                  "contact_force_mobile", "contact_force_base", "q_sat", "q_sat_err"):
            m[k] = float(s[k])
        m["contact_sum"] = float(s["contact_force_base"] + s["contact_force_mobile"])
        m["stress_sum_error"] = float(np.max(np.abs(p["tau_f"] + p["tau_p"] - theta)))
        m["profiles_finite"] = bool(all(np.all(np.isfinite(p[k])) for k in ("u", "tau_f", "tau_p", "phi")))
        ts = result.timeseries
        ke = 0.5 * grain_mass * (ts["sum_volume_u2"] + ts["sum_volume_w2"]) / n_mobile
        m["ke_run_max"] = float(np.max(ke)) if len(ke) else math.nan
        m["ke_run_end"] = float(np.mean(ke[len(ke) // 2:])) if len(ke) else math.nan
    else:  # a probe-only case: the budget of its second half, per unit area (as in result.h5)
        _, bu = probe["budget"]
        half = slice(len(bu["drag_grains"]) // 2, None)
        per_area = 1.0 / (scene.area * units.stress_unit(scene.density_ratio))
        grains = (bu["drag_grains"] + bu["archimedes_grains"])[half] * per_area
        column = (bu["drag_column"] + bu["archimedes_column"])[half] * per_area
        m["fluid_force_grains"], m["fluid_force_column"] = float(np.mean(grains)), float(np.mean(column))
        m["fluid_force_mismatch"] = m["fluid_force_grains"] - m["fluid_force_column"]
        m["fluid_force_mismatch_err"] = float(np.std(grains - column) / math.sqrt(max(1, len(grains) / 10)))
        _, fl = probe["fluid"]
        stress = units.stress_unit(scene.density_ratio)
        m["stress_sum_error"] = float(np.max(np.abs((fl["tau_f"] + fl["tau_p"]) / stress - theta)))
        m["profiles_finite"] = bool(all(np.all(np.isfinite(fl[k])) for k in ("u", "tau_f", "tau_p", "phi")))
    # the exchange over every step of the probe: what the grains received in each solve interval
    # against what the column took, by the solve at its start
    bu_steps, bu = probe["budget"]
    fx_steps, fx = probe["applied"]
    per_area = 1.0 / (scene.area * units.stress_unit(scene.density_ratio))
    loss = dict(zip(bu_steps.tolist(), bu["loss_column"]))
    update = scene.resolved.update_every
    pairs = [(s, f, loss[s - update]) for s, f in zip(fx_steps.tolist(), fx) if s - update in loss]
    if len(pairs) >= 2:
        steps_, got, lost = (np.array(x, float) for x in zip(*pairs))
        tt = steps_ * scene.resolved.timestep
        block = max(4 * update * scene.resolved.timestep, 0.25)
        mean, err, _ = analysis.mean_and_error(tt, (got - lost) * per_area, block, tt[0] - 1e-9, tt[-1] + 1e-9)
        m["exchange_mismatch"], m["exchange_mismatch_err"] = float(mean), float(err)
        m["exchange_received"] = float(np.mean(got) * per_area)
    fr = probe["frames"]
    m["grains_lost"] = bool(len(set(fr["counts"].tolist())) > 1)
    if not m["grains_lost"] and len(fr["step"]):
        mobile = fr["type"] != 2
        z, r = fr["z"], fr["radius"]
        m["max_top"] = float(np.max(np.where(mobile, z, -np.inf)))
        m["min_bottom"] = float(np.min(np.where(mobile, z - r, np.inf)))
        off_plane = bool(scene.planar and np.ptp(fr["y"][mobile]) > 1e-6)  # the dump's y has 6 digits
        m["left_box"] = bool(m["max_top"] > min(scene.box_height, _zhi(scene, bed)) or off_plane)
        m["max_overlap"], m["max_floor_overlap"] = max_overlap(fr, scene.length, scene.width, not scene.planar)
        v2 = fr["vx"] ** 2 + fr["vy"] ** 2 + fr["vz"] ** 2
        mass = grain_mass * 4.0 / 3.0 * math.pi * r**3
        ke = np.sum(np.where(mobile, 0.5 * mass * v2, 0.0), axis=1) / n_mobile
        m["ke_probe_mean"], m["ke_probe_max"] = float(np.mean(ke)), float(np.max(ke))
        m["max_speed"] = float(np.sqrt(np.max(np.where(mobile, v2, 0.0))))
    u_steps, u = probe["u"]
    _, ts = probe["ts"]
    q = ts["sum_volume_u"]
    u = np.asarray(u, float)
    u = u[:, None] if u.ndim == 1 else u
    if probe.get("node_columns") is not None:
        u = u[:, probe["node_columns"]]
    m["probe_solves"] = int(len(u_steps))
    a_u = [alternation(u[:, j]) for j in range(u.shape[1])]
    scale = lambda x: max(abs(float(np.mean(x))), scene.shear_velocity, 1e-9)  # noqa: E731
    spread = [float(np.std(u[:, j]) / scale(u[:, j])) for j in range(u.shape[1])]
    m["u_spread"] = float(np.max(spread)) if spread else math.nan
    # NaN when no probe height moves (a still column) or none has enough solves
    evaluated = [a for a, sp in zip(a_u, spread) if sp > QUIET_SPREAD and not math.isnan(a)]
    m["alternation_u"] = max(evaluated) if evaluated else math.nan
    # the grains' series at the solves (the time series is recorded on every solve)
    m["alternation_grains"] = alternation(q) if np.std(q) > QUIET_SPREAD * max(abs(np.mean(q)), 1e-12) else math.nan
    m["u_finite"] = bool(np.all(np.isfinite(u)))
    m["probe_seconds"] = probe["seconds"]
    m["probe_steps"] = probe["steps"]
    return m


def _shields_span(scene: Scene) -> tuple[float, float]:
    """Θ at the end of a case's run and the largest Θ it drives: the scene's Θ when steady.  A
    forcing case changes Θ before ``FORCING_BY`` (the run's averaging and the probe's last
    profile then see Θ at its end: τ^f + τ^p = Θ holds there, Eq. 16); a periodic one has no
    end value and is not a case of the map."""
    if forcing.is_steady(scene.forcing):
        return scene.shields, scene.shields
    kind, values = forcing.parse(scene.forcing, scene.shields)
    if kind != "table":
        raise ValueError(f"stress case forcing {scene.forcing!r}: only a step, ramp or table has an end value")
    return values[-1], forcing.largest_shields(scene.forcing, scene.shields)


def _zhi(scene: Scene, bed) -> float:
    return fluid_extent(scene, bed)[1]


def verdicts(scene: Scene, m: dict, status: str) -> dict:
    """Pass (True), fail (False) or not evaluated (None) for each of :data:`CHECKS`."""
    if status == "refused":
        return {k: None for k in CHECKS}
    if status == "failed":
        v = {k: None for k in CHECKS}
        v["finite"] = False
        return v
    theta, theta_max = _shields_span(scene)
    v = {}
    finite_keys = ("fluid_force_grains", "fluid_force_column", "fluid_force_mismatch")
    v["finite"] = bool(m.get("u_finite", True) and m.get("profiles_finite", True)
                       and all(math.isfinite(m[k]) for k in finite_keys if k in m))
    v["budget"] = bool(m["stress_sum_error"] <= 1e-8 * max(theta, 1e-3)
                       and abs(m.get("contact_sum", 0.0)) <= 1e-8 * max(theta, 1e-3)) if "stress_sum_error" in m else None
    err = m.get("exchange_mismatch_err", math.nan)
    if "exchange_mismatch" in m and math.isfinite(err):
        v["exchange"] = bool(abs(m["exchange_mismatch"]) <= 3 * err + BUDGET_TOLERANCE * theta_max + 1e-9)
    else:
        v["exchange"] = None  # too few solves in the probe for an error
    a_u, a_g = m.get("alternation_u", math.nan), m.get("alternation_grains", math.nan)
    if math.isnan(a_u):
        v["oscillation"] = True
    else:
        # independent solves give A = 1 within ~1/sqrt(N) (N solves): anticorrelated means
        # beyond three of those, not a white-noise jitter of a nearly resting bed
        white = 3.0 / math.sqrt(max(m.get("probe_solves", 1), 1))
        v["oscillation"] = not (a_u > 1.0 + white and a_u - (0.0 if math.isnan(a_g) else a_g) > OSCILLATION_MARGIN)
    if m.get("grains_lost"):
        v.update(left_box=False, tunnel=None, overlap=None)
    else:
        v["left_box"] = not m.get("left_box", False)
        v["tunnel"] = bool(m.get("min_bottom", 1.0) > 0.0)
        v["overlap"] = bool(max(m.get("max_overlap", 0.0), m.get("max_floor_overlap", 0.0)) <= OVERLAP_LIMIT)
    v["at_rest"] = bool(m.get("ke_probe_max", 0.0) <= REST_KE) if theta_max == 0 else None
    return v


# ---------------------------------------------------------------------------
# running the cases

_STEP = re.compile(r"step (\d+)")
_HEIGHT = re.compile(r"z = ([-+0-9.eE]+)")


def run_case(case: Case, out: Path, cache: Path, retry_failed: bool = False, warned: list | None = None) -> dict:
    """Run one case in ``out/<name>`` (resumable: a stored row of the same definition is
    returned as it is, a failed one too unless ``retry_failed``); return its row (also
    written to ``stress.json``).  ``warned``: the scene's warnings, when the caller has
    them already (:func:`run_campaign`, before its threads start: warnings are global)."""
    d = Path(out) / case.name
    stored = d / "stress.json"
    if stored.exists():
        try:
            row = json.loads(stored.read_text())
            if row.get("case_key") == case.key() and not (retry_failed and row["status"] == "failed"):
                return assess(row)
        except ValueError:
            pass
    d.mkdir(parents=True, exist_ok=True)
    scene = case.scene()
    resolved = scene.resolved
    # a run of an earlier definition of the case (other defaults) is not resumed; the probe is redone
    old = d / "run" / "scene.json"
    if old.exists() and json.loads(old.read_text()).get("scene") != scene.to_dict():
        shutil.rmtree(d / "run")
    shutil.rmtree(d / "probe", ignore_errors=True)
    row = {"case": case.name, "axis": case.axis, "case_key": case.key(), "values": case.values,
           "fix_keywords": case.fix_keywords, "scene": scene.to_dict(), "status": "ok", "message": "",
           "timestep": resolved.timestep, "update_time": resolved.timestep * resolved.update_every,
           "hold_time": resolved.timestep * resolved.hold_every}
    t0 = time.monotonic()
    try:
        row["warnings"] = _warnings_of(scene) if warned is None else warned
        scene.validate()
    except SceneError as exc:
        row.update(status="refused", message=str(exc))
        return _finish(stored, row, scene, {}, t0)
    row["drag_relaxation_time"] = drag_relaxation_time(scene)
    m: dict = {}
    try:
        bed = prepare_bed(scene, settle_time=control().settle_time, cache=cache)
        row["n_grains"] = bed.info["n_mobile"]
        if case.fix_keywords:
            probe = run_probe(scene, bed, bed.restart, d / "probe", case.probe_time, surface=bed.surface,
                              fix_keywords=case.fix_keywords)
            z = probe["fluid"][1]["z"][-1]
            probe["node_columns"] = _probe_nodes(z, bed.surface)
            row["run_seconds"] = probe["seconds"]
            m = measure(scene, bed, None, probe)
        else:
            path = run_scene(scene, control(scene, case.run_time), d / "run", progress=False, cache=cache)
            row["run_seconds"] = time.monotonic() - t0
            result = read_result(path)
            seg, _, _ = source_state(scene, d / "run")
            data = np.load(seg.parent / "data.npz")
            zf = data["fl_z"][-1]
            surface = analysis.surface_height(zf, data["fl_phi"][-1], bed.phi_bed)
            probe = run_probe(scene, bed, seg, d / "probe", PROBE_TIME, surface=surface,
                              nodes=_probe_nodes(zf, surface))
            m = measure(scene, bed, result, probe)
    except Exception as exc:  # a case that goes wrong is a point of the map
        msg = str(exc).split("\n--- last lines")[0]
        row.update(status="failed", message=msg, error_type=type(exc).__name__,
                   traceback=traceback.format_exc(limit=4))
        hit = _STEP.search(msg)
        row["failed_step"] = int(hit.group(1)) if hit else None
        hit = _HEIGHT.search(msg)
        row["failed_height"] = float(hit.group(1)) if hit else None
    return _finish(stored, row, scene, m, t0)


def assess(row: dict) -> dict:
    """The row's checks and status from its measures (so that a stored case is judged by
    the current :func:`verdicts`): ``unstable`` for a run that went through but failed a check."""
    scene = Scene.from_dict(row["scene"])
    ran = row["status"] if row["status"] in ("refused", "failed") else "ok"
    row["checks"] = verdicts(scene, row["measures"], ran)
    row["status"] = "unstable" if ran == "ok" and False in row["checks"].values() else ran
    return row


def _warnings_of(scene: Scene) -> list[str]:
    """Validate ``scene``; return the warnings it gives (the supported range), or raise its
    refusal.  Not from several threads at once (the warnings machinery is global)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene.validate()
    return [str(w.message) for w in caught]


def _finish(stored: Path, row: dict, scene: Scene, m: dict, t0: float) -> dict:
    row["measures"] = m
    row["seconds"] = time.monotonic() - t0
    assess(row)
    stored.parent.mkdir(parents=True, exist_ok=True)
    tmp = stored.with_name(stored.name + ".tmp")
    tmp.write_text(json.dumps(row, indent=1, sort_keys=True, default=_json_default))
    os.replace(tmp, stored)
    return row


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.bool_):
        return bool(x)
    raise TypeError(f"not JSON: {type(x)}")


def run_campaign(out: Path, cases=None, cores: int = 2, cache: Path | None = None, log=print,
                 retry_failed: bool = False) -> list[dict]:
    """Run ``cases`` (default :data:`CASES`) concurrently within ``cores``; return the rows."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cache = Path(cache) if cache else out / "cache"
    cases = list(CASES if cases is None else cases)
    rows = {}

    def done(c: Case, row: dict) -> None:
        rows[c.name] = row
        bad = [k for k, v in row["checks"].items() if v is False]
        log(f"{c.name:28s} {row['status']:9s} {row['seconds']:7.1f} s  {', '.join(bad)} {row['message'][:100]}")

    warned = {}
    for c in cases:
        try:
            warned[c.name] = _warnings_of(c.scene())
        except SceneError:
            warned[c.name] = []
    with warnings.catch_warnings():
        # each case records its own warnings (above); the runs would repeat them
        warnings.simplefilter("ignore", UserWarning)
        with ThreadPoolExecutor(max_workers=max(1, cores)) as pool:
            futures = {pool.submit(run_case, c, out, cache, retry_failed, warned[c.name]): c
                       for c in cases if not c.unguarded}
            for fut in as_completed(futures):
                done(futures[fut], fut.result())
        # the rules are module constants of sedtrans.scene: lifted for these alone, one at a time
        for c in (c for c in cases if c.unguarded):
            saved = {name: getattr(scene_module, name) for name in LIFTED_RULES}
            for name in LIFTED_RULES:
                setattr(scene_module, name, math.inf)
            try:
                done(c, run_case(c, out, cache, retry_failed, warned[c.name]))
            finally:
                for name, value in saved.items():
                    setattr(scene_module, name, value)
    return [rows[c.name] for c in cases]


# ---------------------------------------------------------------------------
# table and map

TABLE_COLUMNS = ("case", "axis", "status", *(f"check_{k}" for k in CHECKS), "density_ratio", "shields", "reynolds",
                 "polydispersity", "geometry", "forcing", "fluctuations", "lid", "grid_fraction", "fix_keywords", "fluid_update", "fluid_window",
                 "fluid_hold", "steps_per_contact", "timestep", "drag_relaxation_time", "update_time",
                 "hold_time", "n_grains", "fluid_force_grains", "fluid_force_column", "fluid_force_mismatch",
                 "fluid_force_mismatch_err", "exchange_mismatch", "exchange_mismatch_err", "contact_sum", "stress_sum_error", "alternation_u",
                 "alternation_grains", "u_spread", "max_overlap", "max_floor_overlap", "min_bottom", "max_speed",
                 "ke_run_end", "ke_probe_max", "q_sat", "run_seconds", "seconds", "message", "warnings")


#: a case stored before a scene field existed ran at its default; before the lid, with none
_SCENE_DEFAULTS = {**{f.name: f.default for f in fields(scene_module.Scene) if isinstance(f.default, (bool, str))},
                   "lid": False}


def _flat(row: dict) -> dict:
    m, sc = row.get("measures", {}), row["scene"]
    flat = {"case": row["case"], "axis": row["axis"], "status": row["status"], "message": row["message"],
            "fix_keywords": row["fix_keywords"], "warnings": " | ".join(row.get("warnings", []))}
    for k, v in row["checks"].items():
        flat[f"check_{k}"] = "" if v is None else ("pass" if v else "FAIL")
    for k in TABLE_COLUMNS:
        if k in flat:
            continue
        v = m.get(k, row.get(k, sc.get(k, _SCENE_DEFAULTS.get(k))))
        flat[k] = "" if v is None else (f"{v:.6g}" if isinstance(v, float) else v)
    return flat


def write_table(rows: list[dict], path: Path) -> Path:
    """The map as CSV: one row per case, the checks (pass, FAIL, empty = not evaluated)
    and the measures behind them."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(TABLE_COLUMNS))
        w.writeheader()
        for row in rows:
            w.writerow(_flat(row))
    os.replace(tmp, path)
    return path


def plot_map(rows: list[dict], path: Path) -> Path:
    """The stability map: one line per case (grouped by axis), one column per check
    (green pass, red fail, grey not evaluated, dark red for a failed run, light blue
    for a refused scene), and the wall time of the case (the cost map) beside it."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    checks = list(CHECKS)
    grid = np.zeros((len(rows), len(checks)))
    code = {None: 0, True: 1, False: 2}
    for i, r in enumerate(rows):
        for j, k in enumerate(checks):
            grid[i, j] = 3 if r["status"] == "refused" else code[r["checks"][k]]
            if r["status"] == "failed" and k == "finite":
                grid[i, j] = 4
    cmap = ListedColormap(["#d9d9d9", "#4daf4a", "#e41a1c", "#9ecae1", "#67000d"])
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10.5, 0.17 * len(rows) + 1.4), sharey=True,
                                 gridspec_kw={"width_ratios": [len(checks), 3]})
    ax.imshow(grid, cmap=cmap, vmin=-0.5, vmax=4.5, aspect="auto", interpolation="nearest")
    ax.set_xticks(range(len(checks)), [k.replace("_", " ") for k in checks], rotation=40, ha="right", fontsize=7)
    ax.set_yticks(range(len(rows)), [f"{'(warned) ' if r.get('warnings') else ''}{r['case']}  [{r['axis']}]"
                                     for r in rows], fontsize=6)
    ax.set_xticks(np.arange(len(checks) + 1) - 0.5, minor=True)
    ax.set_yticks(np.arange(len(rows) + 1) - 0.5, minor=True)
    ax.grid(which="minor", color="white", linewidth=0.6)
    ax.tick_params(which="minor", length=0)
    secs = [r.get("seconds", 0.0) for r in rows]
    colours = ["#67000d" if r["status"] == "failed" else "#9ecae1" if r["status"] == "refused" else "#636363"
               for r in rows]
    bx.barh(range(len(rows)), secs, color=colours)
    bx.set_xscale("log")
    bx.set_xlim(left=0.5)
    bx.set_xlabel("wall time of the case (s, 1 core)", fontsize=7)
    bx.tick_params(labelsize=6)
    fig.suptitle("sedtrans stability map: pass (green), fail (red), not evaluated (grey), "
                 "run stopped (dark red), refused (blue)", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return Path(path)


def _load_rows(out: Path, cases) -> list[dict]:
    rows = []
    for c in cases:
        p = Path(out) / c.name / "stress.json"
        if p.exists():
            row = assess(json.loads(p.read_text()))
            if row["status"] != "refused":  # judged by the current rules (main thread: warnings are global)
                with contextlib.suppress(SceneError):
                    row["warnings"] = _warnings_of(Scene.from_dict(row["scene"]))
            rows.append(row)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="tools/stress.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("command", nargs="?", default="run", choices=("run", "table", "list"),
                    help="run the cases (resumable) then write the table and map; table: only rewrite them "
                         "from the stored cases; list: the cases")
    ap.add_argument("--out", type=Path, default=repo_root() / "stress" / "out")
    ap.add_argument("--cores", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--only", default="", help="comma-separated case names (default: all)")
    ap.add_argument("--retry-failed", action="store_true",
                    help="run again the cases stored as failed (e.g. after an engine rebuild killed them)")
    ap.add_argument("--quick", action="store_true", help="the short campaign of the tests (QUICK_CASES)")
    ap.add_argument("--docs", type=Path, default=None,
                    help="also copy the table and the map into this directory (e.g. docs/)")
    a = ap.parse_args(argv)
    names = [n for n in a.only.split(",") if n] or (list(QUICK_CASES) if a.quick else None)
    by_name = {c.name: c for c in CASES}
    unknown = [n for n in (names or []) if n not in by_name]
    if unknown:
        print(f"unknown case {unknown[0]!r}; cases: {', '.join(by_name)}", file=sys.stderr)
        return 2
    cases = [by_name[n] for n in names] if names else CASES
    if a.command == "list":
        for c in cases:
            print(f"{c.name:28s} {c.axis:15s} {c.values} {c.fix_keywords}")
        return 0
    if a.command == "run":
        t0 = time.monotonic()
        run_campaign(a.out, cases, a.cores, retry_failed=a.retry_failed)
        print(f"campaign: {len(cases)} cases in {time.monotonic() - t0:.0f} s")
    rows = _load_rows(a.out, cases)
    table = write_table(rows, a.out / "stress.csv")
    figure = plot_map(rows, a.out / "stress_map.png")
    print(f"table: {table}\nmap: {figure}")
    if a.docs:
        a.docs.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(table, a.docs / "stress.csv")
        shutil.copyfile(figure, a.docs / "stress_map.png")
    bad = [r["case"] for r in rows if r["status"] in ("failed", "unstable")]
    print(f"{len(rows)} cases: {sum(r['status'] == 'ok' for r in rows)} ok, "
          f"{sum(r['status'] == 'refused' for r in rows)} refused, {len(bad)} failed or unstable"
          + (f" ({', '.join(bad)})" if bad else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
