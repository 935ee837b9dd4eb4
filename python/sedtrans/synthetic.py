"""A small synthetic campaign store, written with the package's own writers.

The notebooks, the report of :mod:`sedtrans.reproduce` and their tests need a
store shaped like a real campaign (the sweeps of ``reproduce/quick``: ``water``,
``air``, ``density-s20``, ``density-s200``, ``exchange``, and ``density-s1000`` so that
λ ∝ s^b has three density ratios above 100) without hours of runs.
:func:`write_store` fills one with results whose numbers come from the paper's own
simple models with the paper's values (Θ_d = 0.12 at s = 2 and 0.004 at s = 2000,
μ_d = 1, μ_s = 6 μ_d, λ = d/2 … d in water and 0.025 s d at large s, a focal point
in air, ⟨w²⟩ = λ g over the moving grains at large s, T_ex = 70 √(d/g) over a record
of 1000 √(d/g)), plus a little noise: every analysis then has a known answer.  Each result is written by :func:`sedtrans.results.write_result` with the
layout of a real run, and each table by :func:`sedtrans.sweep.collect`.  It is
**not** a simulation: nothing here says anything about the model.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import analysis, sweep
from .results import write_result
from .scene import RunControl

__all__ = ["TRUTH", "SWEEPS", "CONTROL", "threshold_of", "write_store"]

#: The values the synthetic store is made from (the paper's, Secs. III-V).
TRUTH = {"mu_d": 1.0, "mu_s": 6.0, "phi_bed": 0.57, "exchange_time": 70.0, "exchange_ratio": 0.3,
         "focal_velocity_over_ustar_d": 3.0, "focal_height": 10.0, "z0_bed_load": 0.08, "static_over_dynamic": 1.6,
         "hop_ratio": 1.0, "moving_velocity": 1.5}

#: The sweeps and their grids (a subset of reproduce/quick, small enough to write in a second).
SWEEPS = {
    "water": {"fixed": {"density_ratio": 2.0, "length": 100.0}, "grid": {"shields": [0.14, 0.16, 0.2, 0.25, 0.3, 0.4,
                                                                                       0.5]},
              "walk": {"parameter": "shields", "direction": "both"}},
    "air": {"fixed": {"density_ratio": 2000.0, "length": 100.0},
            "grid": {"shields": [0.006, 0.01, 0.015, 0.02, 0.03, 0.05]},
            "walk": {"parameter": "shields", "direction": "both"}},
    "density-s20": {"fixed": {"density_ratio": 20.0, "length": 100.0},
                    "grid": {"shields": [0.05, 0.06, 0.08, 0.12]}, "walk": {"parameter": "shields", "direction": "down"}},
    "density-s200": {"fixed": {"density_ratio": 200.0, "length": 100.0},
                     "grid": {"shields": [0.02, 0.03, 0.05, 0.08]}, "walk": {"parameter": "shields", "direction": "down"}},
    "density-s1000": {"fixed": {"density_ratio": 1000.0, "length": 100.0},
                      "grid": {"shields": [0.011, 0.017, 0.025, 0.04]},
                      "walk": {"parameter": "shields", "direction": "down"}},
    # a record of 1000 sqrt(d/g), 14 exchange times: T_ex is measured on >= 10 (analysis.EXCHANGE_MIN_RECORD)
    "exchange": {"fixed": {"density_ratio": 2.0, "length": 100.0}, "grid": {"shields": [0.25, 0.4]},
                 "control": {"snapshot_interval": 1.0, "max_time": 1200.0, "average_time": 1000.0}},
}
CONTROL = {"max_time": 300.0, "average_time": 100.0}


def threshold_of(density_ratio: float) -> float:
    """Θ_d(s) of the store: the power law through the paper's 0.12 at s = 2 and 0.004 at 2000."""
    return 0.12 * (density_ratio / 2.0) ** (math.log(0.004 / 0.12) / math.log(1000.0))


def _transport(s: float, th: float, branch: str, rng):
    """Summary numbers of one synthetic run: n (Eq. 39), ū (Eq. 38 in bed load, constant
    in saltation, Eq. 45, blended between), q_sat (Eq. 31), λ."""
    td = threshold_of(s)
    static = TRUTH["static_over_dynamic"] * td
    if th <= td or (branch == "up" and th < static):
        return 0.0, 0.0, 0.0, math.nan
    n = float(analysis.moving_grain_density(th, td, TRUTH["mu_d"]))
    ud = analysis.threshold_velocity(TRUTH["mu_s"], s)
    bed_load = ud * (math.sqrt(th / td) - math.sqrt(TRUTH["mu_d"] / TRUTH["mu_s"]))
    saltation = 0.8 * math.sqrt(s - 1.0)
    w = 1.0 / (1.0 + (s / 10.0) ** 2)            # bed load below s ~ 10, saltation above
    u = w * bed_load + (1 - w) * saltation
    q = math.pi / 6 * n * u / (TRUTH["phi_bed"] * math.sqrt(s - 1.0))
    lam = w * (0.5 + 1.5 * (th - td)) + (1 - w) * max(1.0, 0.025 * s)
    noise = 1.0 + 0.02 * rng.standard_normal()
    return q * noise, n * noise, u, lam


def _profiles(s: float, th: float, q: float, lam: float, zf, zg):
    """Fluid and grain profiles: ϑ (exponential in saltation, a bump at 1 d in bed load),
    τ^f = Θ − τ^p reaching τ_d near the surface, u from a log law with a focal point
    in saltation."""
    td = threshold_of(s)
    ustar = math.sqrt(th * (s - 1.0))
    w = 1.0 / (1.0 + (s / 10.0) ** 2)
    if q > 0:
        shape = w * np.exp(-0.5 * ((zg - 1.0) / max(lam, 0.3)) ** 2) + (1 - w) * np.exp(-np.clip(zg, 0, None) / lam)
        shape = np.where(zg > -1.5, shape, 0.0)
        theta = q * shape / (np.sum(shape) * (zg[1] - zg[0]))
    else:
        theta = np.zeros_like(zg)
    above = 1.0 - np.cumsum(theta) * (zg[1] - zg[0]) / q if q > 0 else np.zeros_like(zg)
    drop = max(th - td, 0.0) * np.interp(zf, zg, np.clip(above, 0, 1), left=1.0, right=0.0)
    tau_f = np.where(zf < 0, (th - drop) * np.exp(np.clip(zf, -50, 0) / 0.3), th - drop)
    if q > 0 and w < 0.5:
        focal = TRUTH["focal_velocity_over_ustar_d"] * math.sqrt(td * (s - 1.0))   # U_f, Eq. 47
        z0 = TRUTH["focal_height"] * math.exp(-analysis.KAPPA * focal / ustar)
    else:
        z0 = TRUTH["z0_bed_load"]
    u = np.where(zf > z0, ustar / analysis.KAPPA * np.log(np.clip(zf, z0, None) / z0), 0.0)
    u = np.where(zf < 0, 0.0, u)
    phi = TRUTH["phi_bed"] * 0.5 * (1 - np.tanh(zf / 0.6))
    return {"z": zf, "phi": phi, "u": u, "ell": analysis.KAPPA * np.clip(zf, 0, None), "tau_f": tau_f,
            "tau_p": th - tau_f, "fx": np.gradient(tau_f, zf), "flux_density": np.interp(zf, zg, theta)}, theta, z0


def _snapshots(rng, grains: int, times, moving0: float):
    """Grain velocities of a two-state (moving at ~1.5 √(gd) / at rest) Markov chain whose
    n_t (Eq. 53) relaxes with T_ex to n_∞/n_0 = TRUTH["exchange_ratio"] (Eq. 54)."""
    T, r = TRUTH["exchange_time"], TRUTH["exchange_ratio"]
    stop, start = (1 - r) / T, r / T
    dt = float(times[1] - times[0])
    moving = rng.random(grains) < moving0
    vx = np.empty((len(times), grains), np.float32)
    for k in range(len(times)):
        vx[k] = np.where(moving, TRUTH["moving_velocity"] + 0.1 * rng.standard_normal(grains), 0.0)
        u = rng.random(grains)
        moving = np.where(moving, u >= stop * dt, u < start * dt)
    return vx


def _hops(rng, grains: int, snapshots: int, moving: int, u: float, lam: float):
    """Snapshots of ``moving`` grains at u (> √(gd)/2) whose vertical velocities have
    ⟨w²⟩ = TRUTH["hop_ratio"] λ g (Fig. 8: the hop height ⟨w²⟩/g is λ at large s), the
    others at rest."""
    vx = np.zeros((snapshots, grains), np.float32)
    vz = np.zeros((snapshots, grains), np.float32)
    if moving and u > 0.5 and np.isfinite(lam):
        vx[:, :moving] = u
        vz[:, :moving] = rng.choice([-1.0, 1.0], (snapshots, moving)) * math.sqrt(TRUTH["hop_ratio"] * lam)
    return vx, vz


def _write_run(path: Path, scene, control: RunControl, s: float, th: float, branch: str, rng, origin: dict):
    q, n, u, lam = _transport(s, th, branch, rng)
    zf = np.concatenate([np.linspace(-5, 5, 101), np.geomspace(5.2, max(100.0, 0.5 * s), 60)])
    zg = np.arange(-3.0, max(30.0, 8 * (lam if np.isfinite(lam) else 1)), 0.1)
    prof, theta, z0 = _profiles(s, th, q, lam, zf, zg)
    zbar, lam_eq30 = analysis.transport_layer(zg, theta)
    t = np.arange(0.0, 20.0 + control.average_time, 0.1)   # to the end of the averaging window
    area = scene.area
    sum_u = np.full(len(t), n * u * area)
    ts = {"t": t, "q": q * (1 + 0.05 * rng.standard_normal(len(t))), "sum_u": sum_u,
          "sum_u2": np.full(len(t), n * u * u * area)}
    exchange = control.snapshot_interval <= 1.0
    times = np.arange(20.0, 20.0 + (control.average_time if exchange else 40.0), control.snapshot_interval)
    grains = 400 if exchange else 20
    if exchange:
        vx = _snapshots(rng, grains, times, min(0.9, n * area / grains))
        vz = np.zeros_like(vx)
    else:
        vx, vz = _hops(rng, grains, len(times), min(grains, int(round(n * area))), u, lam_eq30)
    snaps = {"t": times, "id": np.arange(1, grains + 1), "radius": np.full(grains, 0.5, np.float32),
             "x": np.tile(np.linspace(0, scene.length, grains, dtype=np.float32), (len(times), 1)),
             "y": np.full((len(times), grains), 0.5, np.float32), "z": np.zeros((len(times), grains), np.float32),
             "vx": vx, "vz": vz}
    summary = {"q_sat": q, "q_sat_err": 0.02 * q + 1e-6, "n": n, "n_err": 0.02 * n + 1e-6, "u_bar": u,
               "u_bar_err": 0.02 * u + 1e-6, "lambda": lam_eq30, "z_bar": zbar, "z0": z0 if q > 0 else math.nan,
               "phi_bed": TRUTH["phi_bed"], "w2": 0.05 * s ** 0.8 if q > 0 else math.nan, "tau_f_bed":
               float(np.interp(0.0, zf, prof["tau_f"])), "t_steady": 20.0, "t_end": 20.0 + control.average_time,
               "n_blocks": control.average_time / control.block_time}
    grain_profiles = {"z": zg, "flux_density": theta, "u_grain": np.where(theta > 0, u, np.nan),
                      "w2": np.zeros_like(zg), "phi_centres": np.interp(zg, zf, prof["phi"])}
    attrs = {**origin, "status": "steady", "stop_reason": "averaged", "bed_key": scene.bed_key(),
             "z_reference": 10.0, "area": area, "timestep": scene.resolved.timestep, "column_zlo": float(zf[0]),
             "synthetic": "sedtrans.synthetic: made from the paper's models, not a simulation"}
    units = {"q_sat": "d sqrt((s-1) g d)", "n": "1/d^2", "u_bar": "sqrt(g d)", "lambda": "d", "z0": "d",
             "profiles/z": "d", "profiles/u": "sqrt(g d)", "profiles/tau_f": "(rho_p - rho_f) g d",
             "snapshots/vx": "sqrt(g d)", "timeseries/t": "sqrt(d/g)"}
    path.mkdir(parents=True, exist_ok=True)
    write_result(path / "result.h5", scene=scene.to_dict(), control=control.to_dict(), attrs=attrs,
                 summary=summary, profiles=prof, grain_profiles=grain_profiles, timeseries=ts, snapshots=snaps,
                 units=units)


def write_store(root: Path, seed: int = 1, sweeps: dict | None = None) -> Path:
    """Write the synthetic store under ``root`` (one sweep directory per entry of ``sweeps``,
    default :data:`SWEEPS`, each with its ``sweep.json``, result files and table).  Returns root."""
    root = Path(root)
    rng = np.random.default_rng(seed)
    for name, spec_values in (SWEEPS if sweeps is None else sweeps).items():
        spec = sweep.load_spec(grid=spec_values["grid"], fixed=spec_values["fixed"],
                               control={**CONTROL, **spec_values.get("control", {})}, walk=spec_values.get("walk"))
        out = root / name
        out.mkdir(parents=True, exist_ok=True)
        sweep.write_spec(out, spec)
        for chain in sweep.chains(spec):
            previous = None
            for e in chain:
                origin = {"start_from": str(previous.resolve()) if previous else "bed at rest",
                          "start_from_shields": chain[e.order - 1].scene.shields if e.order else math.nan}
                _write_run(e.directory(out), e.scene, spec.control, e.scene.density_ratio, e.scene.shields,
                           e.branch, rng, origin)
                previous = e.directory(out)
        sweep.collect(out, runs=sweep.entries(spec))
    return root
