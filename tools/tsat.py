#!/usr/bin/env python3
"""The saturation time, measured: the flux's relaxation after steps of the Shields number.

Sec. V derives T_sat of bed load from a model (Eq. 51, "on the order of few sqrt(d/g)") and
contrasts it with the exchange time it measures (T_ex ~ 70 sqrt(d/g), Fig. 14c). Here each
run is driven by a square wave in Theta (a ``table`` forcing, sedtrans.saturation.square_wave):
``start`` sqrt(d/g) at the high value from the bed at rest (the transient), then ``cycles``
times a half-period at the low value and one at the high value, each change a jump. The
flux around every step (from a fifth of a half-period before it to the next step) is cut
out, the like steps of a case (all up, or all down; every cycle of every bed) are averaged,
and q_inf + (q_0 - q_inf) exp(-(t - t_0)/T_sat) is fitted to the mean, with the jackknife
over the repetitions as its error (sedtrans.saturation.fit_relaxation).

    python tools/tsat.py run --out DIR [--jobs 2] [--only CASE ...]   # resumable
    python tools/tsat.py collect --out DIR [--dir reproduce/tsat]   # runs.csv, segments.csv
    python tools/tsat.py fit [--dir reproduce/tsat]                 # summary.csv from those
    python tools/tsat.py plot [--dir reproduce/tsat]                # relaxation.png from segments.csv

``collect`` writes the committed tables from the run directories (never committed):
``runs.csv`` (one row per run: the schedule as applied, and the plateaus of q, n and u_bar at
each level) and ``segments.csv`` (one row per step: its flux q, and n and u_bar of Eqs. 32-33
from each record's sums, on a grid of lags, records averaged in blocks of ``Case.block``). ``fit`` reads only those two files, so the summary
is reproducible from the committed data: per case and direction T_sat (without and with a
delay), the relaxation times of n and of u_bar apart (erosion/deposition against the grains'
acceleration, Sec. V.A), beside Eq. 51 (with the reproduction campaign's mu_s/mu_d and u_d, and with the same
runs' plateaus), Eq. 51 with u_d of Eq. 36, Eq. 50 linearised with the drag law of Eq. 4,
the exchange time, the scale H/u_* and the column's spin-up time from the momentum it
takes up between the plateaus' profiles (sedtrans.saturation.spin_up_time).
"""
from __future__ import annotations

import math
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import measured
from sedtrans import analysis, saturation, units

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_DIR = ROOT / "reproduce" / "tsat"


@dataclass(frozen=True)
class Case:
    """One protocol: a medium, the two Shields numbers, the square wave, the column."""

    density_ratio: float
    low: float
    high: float
    half_period: float  # sqrt(d/g) at each level
    cycles: int
    start: float  # sqrt(d/g) at ``high`` from the bed at rest, before the first step
    inertia: bool  # Numerics.fluid_inertia
    seeds: tuple
    block: int  # records averaged per lag in segments.csv (one record = one fluid solve): ~80 lags a step
    length: float = 100.0  # d: the small box (the paper's: 1000 d)
    down_only: bool = False  # one step down at ``start`` (``step``), no cycles

    @property
    def forcing(self) -> str:
        if self.down_only:
            return f"step {self.start:g} {self.low:g}"
        return saturation.square_wave(self.low, self.high, self.half_period, self.cycles, self.start)

    @property
    def duration(self) -> float:
        return self.start + (1 if self.down_only else 2 * self.cycles) * self.half_period


#: The campaign. Water: Theta 0.2 <-> 0.4 (both moving in a 100 d box: the quick campaign's
#: down branch transports to 0.13, a bed at rest starts at 0.2); Eq. 51 gives 1-3 sqrt(d/g),
#: so a half-period of 25 leaves >= 8 T_sat to relax with the steady column. Air: Theta
#: 0.05 <-> 0.1 (a bed at rest starts at 0.1, not at 0.05; the window campaign's runs move at
#: 0.05 from 0.1); Eq. 51 at s = 2000 gives ~36, hence 100. With inertia the whole column
#: must take up the change of momentum, Delta(int u dz) ~ H Delta u_* (ln(H/z0) - 1)/kappa,
#: at the rate Delta(u_*^2): ~150 sqrt(d/g) in water (H ~ 20 d above the bed) and ~600 in air
#: (H ~ 1020 d), hence half-periods of 500 and 600 (in air under one spin-up time: the
#: budget allows no more). ``start``: the transient from the bed at rest (water ~20, air ~60:
#: the window campaign's start runs). The number of beds is what the budget of the campaign
#: (about 70 min on 2 cores) allowed.
CASES = {
    "water-steady": Case(2.0, 0.2, 0.4, 25.0, 6, 40.0, False, (1, 2, 3, 4, 5, 6), 2),
    # the first four beds of water-steady: q relaxes over ~7 (down) and ~12 sqrt(d/g) (up), u_bar
    # over 3-4 (Eq. 51's 2-3), n over >~ 30, not resolved in 25: a half-period of 100 for n
    "water-steady-long": Case(2.0, 0.2, 0.4, 100.0, 3, 40.0, False, (11, 12, 13, 14), 8),
    "air-steady": Case(2000.0, 0.05, 0.1, 100.0, 3, 80.0, False, (1, 2, 3, 4), 8),
    # the first two beds of air-steady: q relaxes over 30-50 sqrt(d/g), n over >~ 100, not
    # resolved in 100: a half-period of 300
    "air-steady-long": Case(2000.0, 0.05, 0.1, 300.0, 2, 80.0, False, (11, 12, 13, 14, 15, 16), 24),
    "air-inertia": Case(2000.0, 0.05, 0.1, 600.0, 1, 80.0, True, (1, 2, 3), 40),
    "water-inertia": Case(2.0, 0.2, 0.4, 500.0, 1, 40.0, True, (1, 2, 3), 32),
    # with inertia the start from rest overshoots (the fluid, spun up over a bed at rest, is
    # slowed by the grains only over the column's spin-up: q ~ 4 at t ~ 60 against 1 steady), so
    # the first step down of water-inertia starts from no steady state: a start of 450 here
    "water-inertia-down": Case(2.0, 0.2, 0.4, 500.0, 1, 450.0, True, (21, 22, 23), 32, down_only=True),
    "air-inertia-down": Case(2000.0, 0.05, 0.1, 600.0, 1, 600.0, True, (21, 22, 23), 40, down_only=True),
}
#: The reproduction campaign's friction coefficients and threshold velocity (REPRODUCTION.md of
#: the first quick campaign, Theta_d = 0.133: 7 Shields numbers per medium in 100 d boxes; the
#: regenerated report gives mu_s/mu_d = 1.72 +- 0.17 at Theta_d = 0.084, mu_d = 1.04 and 0.937,
#: no u_d and no T_ex, its exchange record being too short): mu_d from n (Eq. 39),
#: mu_s/mu_d and u_d (the slope of u_bar against sqrt(Theta/Theta_d)) from u_bar (Eq. 38), and
#: Theta_d; T_ex measured at s = 2 (Eq. 54) and the paper's (Fig. 14c). Air has no mu_s/mu_d
#: there (u_bar is not linear in sqrt(Theta/Theta_d) in saltation, Eq. 45).
COMMITTED = {2.0: {"mu_d": (1.05, 0.061), "mu_ratio": (3.06, 0.62), "u_d": (1.66, 0.095),
                   "shields_threshold": (0.133, 0.0099), "exchange_time": (16.7, 3.2)},
             2000.0: {"mu_d": (0.94, 0.016), "mu_ratio": (math.nan, math.nan), "u_d": (math.nan, math.nan),
                      "shields_threshold": (0.00655, 0.00026), "exchange_time": (math.nan, math.nan)}}
PAPER_EXCHANGE_TIME = 70.0  # sqrt(d/g), Fig. 14c
#: From this density ratio on, saltation: no bed-load model (Eq. 51) from the same runs (the
#: paper: bed-load properties for s <~ 10, Sec. VI).
SALTATION = 10.0
#: FROM_START: with the fluid's inertia the start from the bed at rest overshoots (the column,
#: in equilibrium over a bed at rest at its first solve, is slowed by the moving grains only
#: over its spin-up time, hundreds of sqrt(d/g)), so the first step of an inertia case that
#: cycles is not cut out; a ``down_only`` case starts long enough for its one step.
#: Each plateau is the mean over the last PLATEAU_FRACTION of a half-period.
PLATEAU_FRACTION = 0.4
#: The window cut before each step: BEFORE_FRACTION of the half-period (the previous level's
#: end, which has relaxed), at most half the start (the first step's window then stays in
#: the start's second half); the window after it runs to AFTER_FRACTION of the half-period.
BEFORE_FRACTION = 0.2
AFTER_FRACTION = 0.96


def run_dir(out: Path, name: str, seed: int) -> Path:
    return out / f"{name}-s{seed}"


def run_args(name: str, seed: int, out: Path) -> list[str]:
    c = CASES[name]
    t, rest = f"{c.duration:g}", f"{c.duration - c.start / 2:g}"
    return ["--density-ratio", f"{c.density_ratio:g}", "--shields", f"{c.high:g}",
            "--param", f"length={c.length:g}", "--param", f"seed={seed}", "--param", f"forcing={c.forcing}",
            "--param", f"fluid_inertia={'true' if c.inertia else 'false'}",
            # the whole schedule, whatever the steadiness test says: no stop before max_time
            "--max-time", t, "--min-transient", f"{c.start / 2:g}", "--average-time", rest,
            "--min-average-time", rest,
            "--snapshot-interval", "50", "--out", str(run_dir(out, name, seed))]


def run_all(out: Path, jobs: int, only) -> None:
    out.mkdir(parents=True, exist_ok=True)
    todo = [(n, s) for n in (only or CASES) for s in CASES[n].seeds
            if not (run_dir(out, n, s) / "result.h5").exists()]

    def one(item) -> int:
        n, s = item
        with open(Path(str(run_dir(out, n, s)) + ".log"), "a") as fh:
            return subprocess.run(["nice", "sedtrans", "run", "--no-plot", "--no-progress", *run_args(n, s, out)],
                                  stdout=fh, stderr=subprocess.STDOUT).returncode

    with ThreadPoolExecutor(jobs) as pool:
        failed = sum(rc != 0 for rc in pool.map(one, todo))
    if failed:
        sys.exit(f"{failed} runs failed: see their logs in {out}")


def _blocked(x: np.ndarray, block: int, from_end: bool) -> np.ndarray:
    """Means over consecutive blocks of ``block`` along the last axis, the partial block
    dropped at the start (``from_end``: blocks aligned on the last element) or the end."""
    m = (x.shape[-1] // block) * block
    x = x[..., x.shape[-1] - m:] if from_end else x[..., :m]
    return x.reshape(*x.shape[:-1], -1, block).mean(axis=-1)


def fluid_profiles(run: Path, timestep: float):
    """The fluid profile records of a run directory's segments (every profile interval):
    times (sqrt(d/g)), node heights (d), u (sqrt(g d)) and phi; None when it has none."""
    parts = [np.load(p) for p in sorted(Path(run).glob("segments/*/data.npz"))]
    parts = [d for d in parts if "fl_steps" in d.files and len(d["fl_steps"])]
    if not parts:
        return None
    t = np.concatenate([d["fl_steps"] for d in parts]) * timestep
    return t, parts[0]["fl_z"][0], np.vstack([d["fl_u"] for d in parts]), np.vstack([d["fl_phi"] for d in parts])


def step_rows(name: str, res) -> tuple[dict, list[dict]]:
    """A run's row of runs.csv and its rows of segments.csv."""
    c = CASES[name]
    ts = res.timeseries
    t, q = ts["t"], ts["q"]
    theta = ts["shear_velocity"] ** 2 / (c.density_ratio - 1.0)
    steps = saturation.schedule_steps(c.forcing, c.high)
    dt = float(np.median(np.diff(t)))
    # the schedule as applied: Theta of vector 9 after each step's first solve, against the table
    applied = [float(np.max(np.abs(theta[(t > ts_ + dt) & (t < ts_ + c.half_period - dt)] / after - 1.0)))
               for ts_, _, after in steps if ts_ + c.half_period <= t[-1] + dt]
    area = float(res.attrs["area"])
    path = getattr(res, "path", None)
    fluid = fluid_profiles(path.parent, float(res.attrs["timestep"])) if path is not None else None
    plateau = {c.low: [], c.high: []}
    profile = {c.low: [], c.high: []}
    # a down_only case's high level is the end of its start (no half-period at it)
    levels = [(c.start - c.half_period, c.high)] if c.down_only else []
    for ts_, after in levels + [(ts_, after) for ts_, _, after in steps]:
        t1 = ts_ + c.half_period
        if t1 <= t[-1] + dt:
            t0 = t1 - PLATEAU_FRACTION * c.half_period
            w = (t >= t0) & (t < t1 - 0.5 * dt)
            n, u = analysis.moving_grains(float(ts["sum_u"][w].mean()), float(ts["sum_u2"][w].mean()), area)
            plateau[after].append((float(q[w].mean()), n, u))
            if fluid is not None:
                fw = (fluid[0] >= t0) & (fluid[0] < t1)
                if fw.any():
                    profile[after].append((fluid[2][fw].mean(axis=0), fluid[3][fw].mean(axis=0)))
    height = float(res.profiles["z"][-1])  # the column's top above the bed surface (profiles: z from it)
    row = {"case": name, "density_ratio": c.density_ratio, "reynolds": float(res.scene["reynolds"]),
           "seed": int(res.scene["seed"]), "length": c.length,
           "inertia": c.inertia, "forcing": c.forcing, "t_end": float(t[-1]), "steps": len(steps),
           "schedule_max_rel_dev": max(applied) if applied else math.nan, "column_height": height}
    for label, level in (("low", c.low), ("high", c.high)):
        v = np.array(plateau[level]) if plateau[level] else np.full((1, 3), math.nan)
        row[f"shields_{label}"] = level
        row[f"plateaus_{label}"] = len(plateau[level])
        for j, f in enumerate(("q", "n", "u_bar")):
            row[f"{f}_{label}"] = float(np.mean(v[:, j]))
            row[f"{f}_{label}_err"] = float(np.std(v[:, j], ddof=1) / math.sqrt(len(v))) if len(v) > 1 else math.nan
    # the fluid's spin-up time from the plateaus' mean profiles (sedtrans.saturation.spin_up_time)
    if profile[c.low] and profile[c.high]:
        u_lo, u_hi = (np.mean([p[0] for p in profile[lv]], axis=0) for lv in (c.low, c.high))
        phi = np.mean([p[1] for lv in (c.low, c.high) for p in profile[lv]], axis=0)
        row["spin_up"] = saturation.spin_up_time(fluid[1], phi, u_lo, u_hi,
                                                 units.shear_velocity(c.density_ratio, c.low),
                                                 units.shear_velocity(c.density_ratio, c.high))
    else:
        row["spin_up"] = math.nan
    row["git_commit"], row["created"] = res.attrs["git_commit"], res.attrs["created"]
    # n and u_bar of Eqs. 32-33 from each record's sums (one record, not a time average)
    s1, s2 = ts["sum_u"], ts["sum_u2"]
    ok = (s2 > 0) & (s1 != 0)
    series = {"q": q, "n": np.where(ok, s1 ** 2 / (area * np.where(ok, s2, 1.0)), 0.0),
              "u_bar": np.where(ok, s2 / np.where(ok, s1, 1.0), 0.0)}
    rows = []
    # with inertia the start from rest is no steady state (FROM_START): its step is left out
    cut_from = steps[1:] if c.inertia and not c.down_only else steps
    for direction, pick in (("up", lambda a, b: b > a), ("down", lambda a, b: b < a)):
        times = [ts_ for ts_, a, b in cut_from if pick(a, b)]
        window = (min(BEFORE_FRACTION * c.half_period, c.start / 2), AFTER_FRACTION * c.half_period)
        cut = {f: saturation.step_segments(t, x, times, *window) for f, x in series.items()}
        lag, _, kept = cut["q"]
        if not kept:
            continue
        m0 = int(np.count_nonzero(lag < -0.5 * dt))
        blocked = {f: np.hstack([_blocked(seg[:, :m0], c.block, True), _blocked(seg[:, m0:], c.block, False)])
                   for f, (_, seg, _) in cut.items()}
        n_pre = _blocked(cut["q"][1][:, :m0], c.block, True).shape[1]
        bl = c.block * dt
        first = -n_pre * bl + 0.5 * (c.block - 1) * dt  # a block's lag is its centre
        for k, ts_ in enumerate(kept):
            rows.append({"case": name, "direction": direction, "seed": row["seed"], "t_step": ts_,
                         "lag_start": round(float(first), 6), "lag_step": round(bl, 6),
                         **{f: " ".join(f"{v:.3g}" for v in blocked[f][k]) for f in series}})
    return row, rows


def collect(out: Path, directory: Path) -> None:
    from sedtrans.results import read_result
    runs, segs = [], []
    for name, c in CASES.items():
        for seed in c.seeds:
            p = run_dir(out, name, seed) / "result.h5"
            if p.exists():
                row, rows = step_rows(name, read_result(p))
                runs.append(row)
                segs += rows
    if not runs:
        sys.exit(f"no finished run in {out}")
    commits = sorted({r["git_commit"] for r in runs})
    write_csv(directory / "runs.csv", runs, f"one row per run; runs at {' '.join(commits)}")
    write_csv(directory / "segments.csv", segs,
              "one row per step: q (d sqrt((s-1) g d), Eq. 29), n (1/d^2) and u_bar (sqrt(g d)) of Eqs. 32-33 "
              "from each record's sums, at lags lag_start + i lag_step (sqrt(d/g)) from the step; each value "
              "the mean of Case.block records")


read_csv = measured.read_csv


def _mean_err(values, errors):
    """Mean over runs and its error: the spread between them (std/sqrt(n))."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return (float(v.mean()), float(v.std(ddof=1) / math.sqrt(len(v)))) if len(v) > 1 else (math.nan, math.nan)


def fit(directory: Path) -> list[dict]:
    """summary.csv from runs.csv and segments.csv of ``directory``."""
    runs, segs = read_csv(directory / "runs.csv"), read_csv(directory / "segments.csv")
    out = []
    for name, c in CASES.items():
        mine = [r for r in runs if r["case"] == name]
        if not mine:
            continue
        com = COMMITTED[c.density_ratio]
        # the same runs' plateaus: n and u_bar at the two levels (Eqs. 38-39, two points)
        lev = {}
        for label in ("low", "high"):
            lev[label] = {f: _mean_err([float(r[f"{f}_{label}"]) for r in mine], None) for f in ("q", "n", "u_bar")}
        fr = analysis.friction_coefficients([c.low, c.high], [lev["low"]["n"][0], lev["high"]["n"][0]],
                                            [lev["low"]["n"][1], lev["high"]["n"][1]],
                                            [lev["low"]["u_bar"][0], lev["high"]["u_bar"][0]],
                                            [lev["low"]["u_bar"][1], lev["high"]["u_bar"][1]], c.density_ratio,
                                            shields_threshold=com["shields_threshold"][0])
        u_same = fr.extra["u_fit"]
        height = float(np.mean([float(r["column_height"]) for r in mine]))
        reynolds = float(mine[0]["reynolds"])
        for direction in ("up", "down"):
            rows = [r for r in segs if r["case"] == name and r["direction"] == direction]
            if not rows:
                continue
            seg = {f: np.array([[float(x) for x in r[f].split()] for r in rows]) for f in ("q", "n", "u_bar")}
            lag = float(rows[0]["lag_start"]) + np.arange(seg["q"].shape[1]) * float(rows[0]["lag_step"])
            f0 = saturation.fit_relaxation(lag, seg["q"])
            f1 = saturation.fit_relaxation(lag, seg["q"], with_delay=True)
            fn, fu = (saturation.fit_relaxation(lag, seg[f]) for f in ("n", "u_bar"))
            final = c.high if direction == "up" else c.low
            eq51 = saturation.model_saturation_time(com["mu_ratio"][0], com["u_d"][0], c.density_ratio,
                                                    mu_ratio_err=com["mu_ratio"][1], threshold_velocity_err=com["u_d"][1])
            # Eq. 51 is the bed-load model's: in saltation u_bar is not linear in sqrt(Theta/Theta_d)
            # (Eq. 45) and the two-point mu_s/mu_d means nothing
            eq51_same = saturation.model_saturation_time(
                u_same["mu_ratio"], u_same["threshold_velocity"], c.density_ratio, mu_ratio_err=u_same.error("mu_ratio"),
                threshold_velocity_err=u_same.error("threshold_velocity")) \
                if c.density_ratio < SALTATION else (math.nan, math.nan)
            mu_d = com["mu_d"][0]
            out.append({
                "case": name, "density_ratio": c.density_ratio, "inertia": c.inertia, "direction": direction,
                "shields_from": c.low if direction == "up" else c.high, "shields_to": final,
                "half_period": c.half_period,
                "repetitions": f0.n_points, "beds": len({r["seed"] for r in rows}),
                "t_sat": f0["t_sat"], "t_sat_err": f0.error("t_sat"),
                "q_0": f0["q_0"], "q_0_err": f0.error("q_0"), "q_inf": f0["q_inf"], "q_inf_err": f0.error("q_inf"),
                "fit_note": f0.reason or "ok",
                "t_n": fn["t_sat"], "t_n_err": fn.error("t_sat"), "n_0": fn["q_0"], "n_inf": fn["q_inf"],
                "n_fit_note": fn.reason or "ok",
                "t_u": fu["t_sat"], "t_u_err": fu.error("t_sat"), "u_0": fu["q_0"], "u_inf": fu["q_inf"],
                "u_fit_note": fu.reason or "ok",
                "t_sat_delayed": f1["t_sat"], "t_sat_delayed_err": f1.error("t_sat"),
                "delay": f1["delay"], "delay_err": f1.error("delay"), "delayed_fit_note": f1.reason or "ok",
                "eq51_committed": eq51[0], "eq51_committed_err": eq51[1],
                "eq51_same_runs": eq51_same[0], "eq51_same_runs_err": eq51_same[1],
                "mu_ratio_same_runs": u_same["mu_ratio"] if c.density_ratio < SALTATION else math.nan,
                "u_d_same_runs": u_same["threshold_velocity"] if c.density_ratio < SALTATION else math.nan,
                # with u_d of Eq. 36, Eq. 51 depends on mu_d alone (mu_s drops out)
                "eq51_eq36": analysis.saturation_time(mu_d, mu_d, c.density_ratio),
                "drag_law": saturation.drag_law_saturation_time(mu_d, c.density_ratio, reynolds),
                "exchange_time": com["exchange_time"][0], "exchange_time_err": com["exchange_time"][1],
                "exchange_time_paper": PAPER_EXCHANGE_TIME,
                "h_over_ustar": height / units.shear_velocity(c.density_ratio, final),
                # the column's spin-up from the plateaus' profiles, mean over the runs
                "spin_up": float(np.nanmean([float(r["spin_up"]) for r in mine]))
                if any(math.isfinite(float(r["spin_up"])) for r in mine) else math.nan,
                "window_after": float(lag[-1]),
            })
    write_csv(directory / "summary.csv", out, "per case and direction: T_sat fitted to the mean over the steps "
              "(jackknife over them), beside the models; times in sqrt(d/g)",
              {r["git_commit"] for r in runs})
    return out


def plot(directory: Path) -> Path:
    """relaxation.png: per case, the mean q, n and u_bar after the steps, each scaled from its
    fitted start (0) to its fitted end (1), up steps solid, down steps dashed."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    segs = read_csv(directory / "segments.csv")
    names = [n for n in CASES if any(r["case"] == n for r in segs)]
    fig, axes = plt.subplots(2, math.ceil(len(names) / 2), figsize=(4 * math.ceil(len(names) / 2), 6.5),
                             squeeze=False)
    for ax, name in zip(axes.T.flat, names):
        for direction, style in (("up", "-"), ("down", "--")):
            rows = [r for r in segs if r["case"] == name and r["direction"] == direction]
            if not rows:
                continue
            for f, color in (("q", "k"), ("n", "tab:blue"), ("u_bar", "tab:red")):
                seg = np.array([[float(x) for x in r[f].split()] for r in rows])
                lag = float(rows[0]["lag_start"]) + np.arange(seg.shape[1]) * float(rows[0]["lag_step"])
                fit_ = saturation.fit_relaxation(lag, seg)
                if not math.isfinite(fit_["t_sat"]):
                    continue
                ax.plot(lag, (seg.mean(axis=0) - fit_["q_0"]) / (fit_["q_inf"] - fit_["q_0"]), style, color=color,
                        lw=1, label=f"{f} {direction}: {fit_['t_sat']:.3g}")
        ax.axhline(1 - math.exp(-1), color="0.7", lw=0.5)
        ax.set_ylim(-0.3, 1.3)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("t - t_0 (sqrt(d/g))", fontsize=8)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6, loc="lower right")
    for ax in axes.flat[len(names):]:
        ax.set_visible(False)
    fig.suptitle("mean over the steps, 0 at the fit's start, 1 at its end; legend: the fitted time (sqrt(d/g))",
                 fontsize=8)
    fig.tight_layout()
    out = directory / "relaxation.png"
    fig.savefig(out, dpi=60)
    return out


def write_csv(path: Path, rows: list[dict], what: str, commits=()) -> None:
    measured.write_csv(path, rows, "tsat.py", what, commits, "box 100 d x 1 d")


def main(argv=None) -> None:
    def extra(ap):
        ap.add_argument("--jobs", type=int, default=2, help="concurrent runs (default 2)")
        ap.add_argument("--only", nargs="+", choices=sorted(CASES), help="cases to run (default all)")
    a = measured.parse_args(__doc__, ["run", "collect", "fit", "plot"], DEFAULT_DIR, argv, extra)
    if a.what == "run":
        run_all(a.out, a.jobs, a.only)
        return
    if a.what == "plot":
        print(plot(a.dir))
        return
    if a.what == "collect":
        collect(a.out, a.dir)
    for r in fit(a.dir):
        print(f"{r['case']:14s} {r['direction']:4s} {r['shields_from']:g}->{r['shields_to']:g} "
              f"reps={r['repetitions']:<3d} T_sat={r['t_sat']:.3g}+-{r['t_sat_err']:.2g} "
              f"(delayed {r['t_sat_delayed']:.3g}+-{r['t_sat_delayed_err']:.2g}, delay {r['delay']:.2g}) "
              f"q {r['q_0']:.3g}->{r['q_inf']:.3g} T_n={r['t_n']:.3g}+-{r['t_n_err']:.2g} "
              f"T_u={r['t_u']:.3g}+-{r['t_u_err']:.2g}  Eq51 {r['eq51_committed']:.3g}+-{r['eq51_committed_err']:.2g} "
              f"(same runs {r['eq51_same_runs']:.3g}, Eq36 {r['eq51_eq36']:.3g}, drag law {r['drag_law']:.3g}) "
              f"H/u* {r['h_over_ustar']:.3g} spin-up {r['spin_up']:.3g}  [{r['fit_note']}]")


if __name__ == "__main__":
    main()
