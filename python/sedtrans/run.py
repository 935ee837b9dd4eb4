"""Running one scene: bed from the cache, transport in resumable segments, result.h5.

The run directory and its segments are kept by :class:`sedtrans.segments.RunStore`;
what the deck records is declared in :mod:`sedtrans.records`; the physics of the
result is in :mod:`sedtrans.analysis`.  This module runs the loop and assembles.

The flux is declared statistically steady by a drift test on block averages
(:func:`sedtrans.analysis.steady_start`); the run then goes on for the
averaging time and the result averages over [t_steady, t_end].
"""
from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from . import analysis, blocking, column, decks, engine, identity, integrity, rawio, records, results, schema, units
from .bed import Bed, prepare_bed
from .deckvalues import transport_values
from .scene import MIN_TARGET_BLOCKS, RunControl, Scene
from .segments import RunStore, StoreError

__all__ = ["RunError", "run_scene", "source_state", "build_result", "intervals"]


class RunError(StoreError):
    pass


def intervals(scene: Scene, control: RunControl) -> records.Intervals:
    """The recording intervals of a scene (see :func:`sedtrans.records.intervals`)."""
    return records.intervals(scene.resolved.timestep, scene.resolved.update_every, control)


def _flux_series(scene: Scene, bed: Bed, data: dict, dt: float):
    t = data["ts_steps"] * dt
    q = analysis.saturated_flux(data["ts_sum_volume_u"], scene.area, bed.phi_bed, scene.density_ratio) \
        if len(t) else np.empty(0)
    return t, q


class _Progress:
    """A progress bar over simulated time (tqdm), with the flux so far; redrawn at
    most every half second."""

    def __init__(self, label: str, total: float, enabled: bool):
        self._last = 0.0
        self.bar = None
        if enabled:
            from tqdm import tqdm
            self.bar = tqdm(total=round(total, 2), desc=label, unit="t", dynamic_ncols=True,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| t={n:.1f}/{total:.0f} "
                                       "[{elapsed}<{remaining}] {postfix}", file=sys.stderr)

    def set(self, t: float, force: bool = False, **post) -> None:
        if self.bar is None or (not force and time.monotonic() - self._last < 0.5):
            return
        self._last = time.monotonic()
        self.bar.n = round(min(t, self.bar.total), 2)
        if post:
            self.bar.set_postfix_str(", ".join(f"{k}={v}" for k, v in post.items()), refresh=False)
        self.bar.refresh()

    def total(self, total: float) -> None:
        if self.bar is not None:
            self.bar.total = round(total, 2)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_scene(scene: Scene, control: RunControl, out: Path, *, progress: bool | None = None,
              cache: Path | None = None, on_progress=None, start_from: Path | None = None) -> Path:
    """Run a scene to a statistically steady flux and write ``out/result.h5``.

    Resumable: rerunning on the same ``out`` continues from the last completed
    segment; a finished run returns its result at once.

    Parameters
    ----------
    progress : bool, optional
        Show a progress bar (default: when stderr is a terminal).
    cache : Path, optional
        Bed cache (default :func:`sedtrans.bed.cache_dir`).
    on_progress : callable, optional
        Called as ``on_progress(t, goal)`` with the simulated time reached and the
        time the run expects to end at (for sweeps).
    start_from : Path, optional
        A finished run directory (same bed: grains, box, contacts, seed) whose final state
        (grains and fluid) this run starts from, instead of the bed at rest: a walk down in
        Shields number from a moving state (threshold protocol).  Recorded in the result.

    Returns
    -------
    Path of ``result.h5``.
    """
    scene.validate()
    control.validate()
    if progress is None:
        progress = sys.stderr.isatty()
    source = source_state(scene, start_from) if start_from is not None else None
    commit = results.git_commit()  # the code the run started with (the tree may change under a long run)
    with RunStore(out) as store:
        store.claim({**identity.record(scene), "control": control.to_dict(),
                     "start_from": str(Path(start_from).resolve()) if start_from is not None else None})
        if store.result_path.exists():
            return store.result_path
        bed = prepare_bed(scene, settle_time=control.settle_time, nprocs=int(control.nprocs), cache=cache)
        iv = intervals(scene, control)
        store.open_segments(source[2] if source is not None else 0)
        bar = _Progress(scene.label, control.max_time, progress)
        try:
            data, t0, t_end, reason = _run_segments(scene, control, bed, iv, store, bar, on_progress, source)
        finally:
            bar.close()
        origin = {"start_from": str(Path(start_from).resolve()) if source else "bed at rest",
                  "start_from_shields": source[1]["shields"] if source else math.nan, "git_commit": commit}
        return build_result(scene, control, bed, store.result_path, data, t0, t_end, iv, reason, origin)


def source_state(scene: Scene, start_from: Path) -> tuple[Path, dict, int]:
    """The final state of a finished run, for ``scene`` to continue from.

    What ``run_scene(..., start_from=)`` starts from, and what a tool continuing a run
    (a probe, a paired comparison) reads.

    Parameters
    ----------
    scene : Scene
        The scene that continues; its bed (grains, box, contacts, seed) must be the run's.
    start_from : Path
        A run directory with at least one completed segment.

    Returns
    -------
    (restart, scene, step)
        The restart file of the run's last completed segment (checked against the digest
        ``state.json`` holds for it), the run's own scene as a dict (``Scene.to_dict``) and
        the engine's step count at that state.  The segment's processed records are
        ``restart.parent / "data.npz"`` (:mod:`sedtrans.segments`).

    Raises
    ------
    RunError
        Not a run directory, another bed, no completed segment, or its restart missing.
    sedtrans.integrity.CorruptFileError
        The restart is not the file the segment wrote.
    """
    src = Path(start_from).resolve()
    try:
        ident = integrity.read_json(src / "scene.json", "sedtrans run identity", ("scene",))
        older = identity.schema_mismatch(ident)
        if older:
            raise RunError(f"start_from {src}: {older}; start from a run made by this version")
        state = integrity.check_state(src / "state.json")
    except integrity.CorruptFileError as exc:
        raise RunError(f"start_from {src}: not a sedtrans run directory ({exc})") from None
    other = Scene.from_dict(ident["scene"])
    # the same grains, box and contacts; the time step the bed was settled with may differ
    # (a state reached at t_c/50 can go on at t_c/25: positions, velocities and the contact
    # histories, which are displacements, do not depend on dt)
    def grains(s: Scene) -> dict:
        return {k: v for k, v in s.bed_dict().items() if k != "steps_per_contact"}

    if grains(other) != grains(scene):
        raise RunError(f"start_from {src}: its bed differs from this scene's (grains, box, contacts or seed); "
                       "a run can start only from a run on the same bed")
    if not state["segments"]:
        raise RunError(f"start_from {src}: the run has no completed segment")
    restart = src / "segments" / f"{state['segments'][-1]['index']:04d}" / "segment.restart"
    if not restart.exists():
        raise RunError(f"start_from {src}: no restart file {restart.name} in its last segment")
    integrity.check_restart(restart, state["segments"][-1].get("restart"))
    return restart, other.to_dict(), int(state["segments"][-1]["step_end"])


def _plan(t, q, t_end: float, control: RunControl):
    """Where the run stands: (t_steady or None, the time it expects to end at, the reason
    to stop now or None).  Fixed averaging: ``average_time`` after steadiness.  Target
    error: until the error of q over [t_steady, t_end] (:func:`sedtrans.blocking.window`)
    has reached its plateau and is within the target (over at least MIN_TARGET_BLOCKS
    blocks and ``min_average_time``); the next goal is the time the error should take to
    get there, falling as 1/sqrt(averaging time), or, without a plateau, twice the
    averaging so far (one more doubling of the blocks)."""
    block = control.block_time
    t0 = analysis.steady_start(t, q, block, control.min_transient) if len(t) else None
    if t_end >= control.max_time - 1e-9:
        return t0, control.max_time, "max_time"
    if t0 is None:
        return None, control.max_time, None
    if control.target_error is None:
        goal = min(control.max_time, t0 + control.average_time)
        return t0, goal, ("averaged" if t_end >= goal - 1e-9 else None)
    w = blocking.window(t, q, t0, t_end)
    target = control.target_error * abs(w.mean)
    averaged = t_end - t0
    long_enough = averaged >= max(control.min_average_time, MIN_TARGET_BLOCKS * block) - 1e-9
    if w.plateau and w.error <= target and long_enough:
        return t0, t_end, "target_error"
    need = max(MIN_TARGET_BLOCKS * block, control.min_average_time) - averaged
    if not w.plateau:
        need = max(need, averaged)
    elif w.error > 0 and target > 0:
        need = max(need, averaged * ((w.error / target) ** 2 - 1.0))
    return t0, min(control.max_time, t_end + max(need, block)), None


def _current_surface(data: dict, bed: Bed) -> float:
    """The bed surface (phi = phi_b/2) of the latest fluid profile, else the settled bed's."""
    if len(data.get("fl_steps", ())) == 0:
        return bed.surface
    return analysis.surface_height(data["fl_z"][-1], data["fl_phi"][-1], bed.phi_bed)


def _run_segments(scene, control, bed, iv, store, bar, on_progress, source=None):
    while True:
        data = store.load()
        t, q = _flux_series(scene, bed, data, iv.dt)
        t_end = store.step_end * iv.dt
        t0, goal, reason = _plan(t, q, t_end, control)
        bar.total(goal)
        post = {"q": f"{np.mean(q[t >= t_end - control.block_time]):.4g}"} if len(q) else {}
        if t0 is not None:
            post["steady_from"] = f"{t0:.0f}"
        bar.set(t_end, force=True, **post)
        if on_progress is not None:
            on_progress(t_end, goal)
        if reason is not None:
            return data, t0, t_end, reason
        index, seg = store.next_segment()
        steps = min(iv.segment, int(math.ceil((goal - t_end) / iv.dt / iv.snapshot)) * iv.snapshot)
        restart_in = store.last_restart()
        if restart_in is None:
            restart_in = source[0] if source is not None else integrity.check_restart(bed.restart)
        header = (f"sedtrans transport segment {index} of scene {scene.label}\n"
                  f"scene: {json.dumps(scene.to_dict(), sort_keys=True)}\n"
                  f"bed: {bed.path}" + (f"\nstarted from: {source[0]}" if source is not None else ""))
        decks.write_deck(seg / "transport.in", "transport.in",
                         transport_values(scene, bed, iv, restart_in, steps, _current_surface(data, bed)),
                         header)
        thermo = rawio.ThermoReader()
        flux_scale = scene.area * bed.phi_bed * units.flux_unit(scene.density_ratio)
        step_name, flux_name = (records.thermo_header_name(f) for f in ("step", "c_sums[1]"))

        def on_line(line):
            row = thermo(line)
            if row is not None:
                tt = (row[step_name] - store.origin) * iv.dt
                bar.set(tt, q=f"{row[flux_name] / flux_scale:.4g}")
                if on_progress is not None:
                    on_progress(tt, goal)

        engine.run_deck("transport.in", seg, nprocs=int(control.nprocs), on_line=on_line)
        store.complete(index, seg, steps, control.profile_bin)


def _window(times, start: float) -> np.ndarray:
    return np.asarray(times) >= start - 1e-9


def build_result(scene: Scene, control: RunControl, bed: Bed, path: Path, data: dict, t0, t_end: float,
                 iv: records.Intervals, stop_reason: str = "averaged", origin: dict | None = None) -> Path:
    """Average the recorded data over [t_steady, t_end] and write ``result.h5``.
    ``stop_reason``: ``averaged`` (average_time after steadiness), ``target_error``
    (the error target was met) or ``max_time``."""
    s = scene.density_ratio
    area = scene.area
    stress = units.stress_unit(s)
    t, q = _flux_series(scene, bed, data, iv.dt)
    steady = t0 is not None
    ta = t0 if steady else max(control.min_transient, t_end - control.average_time)
    block = control.block_time

    q_sat, q_err, nblocks = analysis.mean_and_error(t, q, block, ta, t_end)
    q_window = blocking.window(t, q, ta, t_end)   # its correlation time and plateau, for the attrs
    n, n_err, u_bar, u_bar_err = analysis.moving_grains_with_errors(
        t, data["ts_sum_u"], data["ts_sum_u2"], area, ta, t_end)
    n_above, n_above_err, u_bar_above, u_bar_above_err = analysis.moving_grains_with_errors(
        t, data["ts_sum_u_above"], data["ts_sum_u2_above"], area, ta, t_end)

    # momentum budget per unit area, in (rho_p - rho_f) g d (fix_rans_column/README.md)
    per_area = 1.0 / (area * stress)
    series = {
        "fluid_force_grains": (data["ts_drag_grains"] + data["ts_archimedes_grains"]) * per_area,
        "fluid_force_column": (data["ts_drag_column"] + data["ts_archimedes_column"]) * per_area,
        "contact_force_mobile": data["ts_contact_force_mobile"] * per_area,
        # contacts only: the frozen grains (fixed, not integrated) also carry the fluid's force
        "contact_force_base": (data["ts_contact_force_base"] - data["ts_fluid_force_held"]) * per_area,
    }
    series["fluid_force_mismatch"] = series["fluid_force_grains"] - series["fluid_force_column"]
    budget = {}
    for name, x in series.items():
        budget[name], budget[f"{name}_err"], _ = analysis.mean_and_error(t, x, block, ta, t_end)

    # fluid profiles (instantaneous records) averaged over the window
    fw = _window(data["fl_steps"] * iv.dt, ta)
    if not fw.any():
        raise RunError(f"{path.parent}: no fluid profile in the averaging window [{ta:g}, {t_end:g}]")
    fluid = {k[3:]: data[k][fw].mean(axis=0) for k in data if k.startswith("fl_") and k != "fl_steps"}
    zf = fluid["z"]
    phi_b = bed.phi_bed  # the one phi_b of q_sat (Eq. 29), the flux density and z = 0
    z_ref = analysis.surface_height(zf, fluid["phi"], phi_b)
    z_rel = zf - z_ref

    # grain profiles: a record averages the profile interval before it, so keep those
    # inside [t_steady, t_end]
    gw = _window(data["gp_steps"] * iv.dt, ta + iv.profile * iv.dt)
    sum_v, sum_vu, sum_vw2 = analysis.time_averaged_bin_sums(
        data["gp_count"][gw], data["gp_volume"][gw], data["gp_volume_u"][gw], data["gp_volume_w2"][gw])
    width = data["gp_bin"]
    zg = data["gp_coord"] - z_ref
    flux_density = analysis.flux_density(sum_vu, area, phi_b, width, s)
    with np.errstate(invalid="ignore", divide="ignore"):
        u_grain = np.where(sum_v > 0, sum_vu / sum_v, np.nan)
        w2 = np.where(sum_v > 0, sum_vw2 / sum_v, np.nan)
    zbar, lam = analysis.transport_layer(zg, flux_density)
    z0 = analysis.log_layer_roughness(z_rel, fluid["u"], fluid["tau_p"], scene.shear_velocity,
                                      scene.fluid_density, column.ColumnParams.kappa, scene.viscosity)

    summary = {"q_sat": q_sat, "q_sat_err": q_err, "n": n, "n_err": n_err, "u_bar": u_bar, "u_bar_err": u_bar_err,
               "n_above": n_above, "n_above_err": n_above_err, "u_bar_above": u_bar_above,
               "u_bar_above_err": u_bar_above_err,
               "lambda": lam, "z_bar": zbar, "z0": z0, "phi_bed": phi_b,
               "w2": analysis.mean_vertical_energy(zg, sum_vw2, sum_v),
               "t_steady": ta, "t_end": t_end, "n_blocks": nblocks,
               "tau_f_bed": float(np.interp(0.0, z_rel, fluid["tau_f"]) / stress), **budget}
    profiles = {"z": z_rel, "phi": fluid["phi"], "u": fluid["u"], "ell": fluid["ell"],
                "tau_f": fluid["tau_f"] / stress, "tau_p": fluid["tau_p"] / stress, "fx": fluid["fx"],
                "flux_density": np.interp(z_rel, zg, flux_density, left=0.0, right=0.0)}
    grain_profiles = {"z": zg, "flux_density": flux_density, "u_grain": u_grain, "w2": w2,
                      "phi_centres": sum_v / (area * width)}
    columns = (*records.timeseries_columns(), *records.BUDGET)
    timeseries = {"t": t, "q": q, **{c.name: data[f"ts_{c.name}"] for c in columns}}
    sw = _window(data["sn_steps"] * iv.dt, ta)  # the steady window only: the snapshots are the bulk
    snapshots = {"t": data["sn_steps"][sw] * iv.dt, "id": data["sn_id"],
                 **{k: data[f"sn_{k}"][sw] for k in ("x", "y", "vx", "vz")},
                 "z": data["sn_z"][sw] - np.float32(z_ref),
                 "radius": data["sn_radius"][0] if len(data["sn_radius"]) else np.empty(0, np.float32)}
    if set(summary) != set(schema.summary_names()):
        raise RunError(f"summary and sedtrans.schema disagree: {sorted(set(summary) ^ set(schema.summary_names()))}")
    summary = {k: summary[k] for k in schema.summary_names()}
    unit = {**schema.summary_units(),
            "profiles/z": "d", "profiles/u": "sqrt(g d)", "profiles/ell": "d",
            "profiles/tau_f": "(rho_p - rho_f) g d", "profiles/tau_p": "(rho_p - rho_f) g d",
            "profiles/fx": "m g / d^3", "profiles/flux_density": "sqrt((s-1) g d)", "profiles/phi": "1",
            "profiles/grains/z": "d", "profiles/grains/flux_density": "sqrt((s-1) g d)",
            "profiles/grains/u_grain": "sqrt(g d)", "profiles/grains/w2": "g d",
            "timeseries/t": "sqrt(d/g)", "timeseries/q": "d sqrt((s-1) g d)",
            **{f"timeseries/{c.name}": c.units for c in columns},
            "snapshots/t": "sqrt(d/g)", "snapshots/x": "d", "snapshots/y": "d", "snapshots/z": "d",
            "snapshots/vx": "sqrt(g d)", "snapshots/vz": "sqrt(g d)", "snapshots/radius": "d"}
    attrs = {**(origin or {"start_from": "bed at rest", "start_from_shields": math.nan}),
             "status": "steady" if steady else "not_steady", "stop_reason": stop_reason,
             "bed_key": bed.info["key"], "scene_key": scene.key(), "identity_schema": identity.SCHEMA_VERSION,
             "z_reference": z_ref,
             "area": area, "timestep": iv.dt, "column_zlo": zf[0],
             "q_sat_correlation_time": q_window.correlation_time, "q_sat_plateau": q_window.plateau}
    return results.write_result(path, scene=scene.to_dict(), control=control.to_dict(),
                                attrs=attrs, summary=summary, profiles=profiles, grain_profiles=grain_profiles,
                                timeseries=timeseries, snapshots=snapshots, units=unit)
