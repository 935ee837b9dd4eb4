#!/usr/bin/env python3
"""The fluid's time average, measured: q_sat, u_bar, lambda and n against ``fluid_window``.

Eq. 8's force on the fluid is an ensemble average, "and also time averaging" (Sec. II.C).
The fix averages the grains' data over ``fluid_window`` solve intervals (a running average
with weight 1/window per block of ``update_every * timestep`` sqrt(d/g); see the fix's
README, ``window``).  This tool runs, for each medium, the same scene with the default
window (1 block) and with windows of about one and of several hop times, each started
from the final state of a moving run at higher Shields number (a bed at rest does not
start near threshold in air), on two to six beds (seeds, PLAN), and tabulates the results.

    python tools/window.py run --out DIR [--jobs 2]    # 44 runs and 10 start runs (resumable), ~45 min on 2 cores
    python tools/window.py run --out DIR --length 1000 # the paper's box: 6 runs and 2 start runs
    python tools/window.py summary --out DIR --csv reproduce/window/runs.csv \
        --compare reproduce/window/summary.csv [--fixed-from air=160]

The hop time of each run is measured from its snapshots as
T_hop = 2 sqrt(<w^2>)/g over the moving grains (u > sqrt(g d)/2, the paper's criterion of
Sec. V.B), the flight time of a ballistic hop with that vertical speed.  Every run of a
medium is also averaged over one common window (FIXED_FROM to its end) for q, n and u_bar.
"""
from __future__ import annotations

import argparse
import itertools
import math
import subprocess
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

import measured
from sedtrans import analysis, blocking

#: Per medium: the moving state it starts from, the Shields numbers measured, the windows
#: (in blocks of 90 steps x 0.0021 = 0.189 sqrt(d/g)) and the run control (sqrt(d/g)).
#: Air: 2 sqrt(<w^2>)/g of the moving grains is 7 sqrt(d/g) at Theta = 0.1 and a hop to
#: the transport layer's height (lambda ~ 40 d) lasts 2 sqrt(2 lambda/g) ~ 18, so 90 blocks
#: (17 sqrt(d/g)) ~ one to two hops and 270 ~ three to seven.  Water: 2 sqrt(<w^2>)/g ~
#: 0.5 sqrt(d/g) at Theta = 0.3 (bed load), so 3 blocks ~ one hop, 15 ~ five and 50 ~ twenty.  The transient is the same for every window of a medium and
#: is at least twice the longest window's memory.
MEDIA = {
    "air": {"density_ratio": 2000.0, "start_shields": 0.1, "windows": [1, 90, 270],
            "start": ["--max-time", "80", "--min-transient", "30", "--average-time", "40",
                      "--min-average-time", "0"],
            "control": ["--min-transient", "110", "--average-time", "150", "--min-average-time", "150",
                        "--max-time", "260"]},
    "water": {"density_ratio": 2.0, "start_shields": 0.3, "windows": [1, 3, 15, 50],
              "start": ["--max-time", "60", "--min-transient", "20", "--average-time", "30",
                        "--min-average-time", "0"],
              "control": ["--min-transient", "40", "--average-time", "150", "--min-average-time", "150",
                          "--max-time", "190"]},
}
#: sqrt(d/g): start of the common averaging window; the flux has relaxed from the start
#: state by then in every run (air: by t ~ 80 at Theta = 0.03, water by ~40 at 0.14, the
#: longest windows the latest; both beyond twice the longest window).
FIXED_FROM = {"air": 120.0, "water": 60.0}
#: A run's flux has stopped when its mean over the last STOP_TIME sqrt(d/g) is below
#: STOP_FLUX d sqrt((s-1) g d): 0.5% of the smallest moving flux here (~0.02; one grain
#: moving in the 100 d box carries ~0.01 in air, ~0.01 in water).
STOP_TIME = 20.0
STOP_FLUX = 1e-4
#: (medium, Shields number, seeds, windows) in the order run: whole, paired points first, so
#: that an interrupted campaign still compares; more beds where the flux is intermittent.
#: The last entry places a window of one rms hop time (30 blocks = 5.7 sqrt(d/g)) in air.
PLAN = [("air", 0.03, [1, 2], None), ("water", 0.14, [1, 2], None), ("air", 0.03, [3, 4], None),
        ("water", 0.14, [3, 4], None), ("air", 0.05, [1, 2], None), ("air", 0.03, [1, 2], [30]),
        ("air", 0.03, [5, 6], [1, 270]), ("air", 0.05, [3, 4], [1, 270])]
#: PLANS[box length in d]: the runs in the quick campaign's box (100 d) and in the paper's
#: (1000 d: ten times the grains, so one bed, at a Shields number of each medium's moving
#: branch near threshold: air 0.02 with ~28 moving grains, water 0.14 with 18-26).
PLANS = {100.0: PLAN, 1000.0: [("water", 0.14, [1], None), ("air", 0.02, [1], [1, 90])]}
LENGTH = 100.0  # d: the box of this invocation (--length), a key of PLANS
COMPARED = ("q_fix", "u_bar_fix", "lambda", "n_fix", "q_sat")
FIELDS = ["q_sat", "n", "u_bar", "lambda", "z_bar", "w2"]


def _run(args: list[str], log: Path) -> int:
    with open(log, "a") as fh:
        return subprocess.run(["nice", "sedtrans", "run", "--no-plot", "--no-progress", *args],
                              stdout=fh, stderr=subprocess.STDOUT).returncode


def start_dir(out: Path, medium: str, seed: int) -> Path:
    return out / f"start-{medium}-s{seed}"


def run_dir(out: Path, medium: str, shields: float, window: float, seed: int) -> Path:
    return out / f"{medium}-th{shields:g}-w{window:g}-s{seed}"


def scene_args(medium: str, shields: float, seed: int) -> list[str]:
    return ["--density-ratio", f"{MEDIA[medium]['density_ratio']:g}", "--shields", f"{shields:g}",
            "--param", f"length={LENGTH:g}", "--param", f"seed={seed}"]


def run_all(out: Path, jobs: int) -> None:
    """Every run of PLANS[LENGTH], ``jobs`` at a time, each after its bed's start run (made once)."""
    out.mkdir(parents=True, exist_ok=True)
    locks = {(m, s): threading.Lock() for m, _, seeds, _ in PLANS[LENGTH] for s in seeds}

    def one(m: str, th: float, w: float, seed: int) -> int:
        spec, d = MEDIA[m], run_dir(out, m, th, w, seed)
        if (d / "result.h5").exists():
            return 0
        with locks[(m, seed)]:  # two runs of one bed never make its start run twice
            if not (start_dir(out, m, seed) / "result.h5").exists():
                rc = _run([*scene_args(m, spec["start_shields"], seed), *spec["start"],
                           "--out", str(start_dir(out, m, seed))], out / f"start-{m}-s{seed}.log")
                if rc != 0:
                    return rc
        return _run([*scene_args(m, th, seed), "--param", f"fluid_window={w:g}", *spec["control"],
                     "--start-from", str(start_dir(out, m, seed)), "--out", str(d)], Path(str(d) + ".log"))

    with ThreadPoolExecutor(jobs) as pool:
        tasks = [pool.submit(one, m, th, w, seed) for m, th, seeds, windows in PLANS[LENGTH] for seed in seeds
                 for w in windows or MEDIA[m]["windows"]]
        failed = sum(f.result() != 0 for f in tasks)
    if failed:
        sys.exit(f"{failed} runs failed: see their logs in {out}")


def hop_time(res) -> float:
    """2 sqrt(<w^2>)/g over the moving grains (u > sqrt(g d)/2, Sec. V.B) of a run's
    snapshots in its steady window (sqrt(d/g)): the flight time of a ballistic hop."""
    snap = res.snapshots()
    w2, _, _ = analysis.moving_vertical_energy(snap["t"], snap["vx"], snap["vz"])
    return 2.0 * math.sqrt(w2) if w2 > 0 else math.nan


def stopped(res) -> bool:
    """Whether the flux stopped: q over the last STOP_TIME of the run below STOP_FLUX."""
    ts = res.timeseries
    last = ts["t"] >= ts["t"][-1] - STOP_TIME
    return bool(np.mean(ts["q"][last]) < STOP_FLUX)


def fixed_window(res, t0: float) -> dict:
    """q (Eq. 29), n and u_bar (Eqs. 32-33) over [t0, t_end] of the run's records, with the
    blocking errors of sedtrans.blocking: one window for every run of a medium, where the
    steady start each run finds for itself differs by up to ~100 sqrt(d/g) near threshold."""
    ts, s = res.timeseries, res.summary
    t1 = float(s["t_end"]) + 1e-6
    q = blocking.window(ts["t"], ts["q"], t0, t1)
    n, n_err, u, u_err = analysis.moving_grains_with_errors(ts["t"], ts["sum_u"], ts["sum_u2"],
                                                            float(res.attrs["area"]), t0, t1)
    return {"q_fix": q.mean, "q_fix_err": q.error, "q_fix_plateau": bool(q.plateau),
            "n_fix": n, "n_fix_err": n_err, "u_bar_fix": u, "u_bar_fix_err": u_err}


def summarize(out: Path, csv_path: Path | None) -> list[dict]:
    from sedtrans.results import read_result
    rows = []
    for m, th, seeds, windows in PLANS[LENGTH]:
        spec = MEDIA[m]
        for w in windows or spec["windows"]:
            for seed in seeds:
                p = run_dir(out, m, th, w, seed) / "result.h5"
                if not p.exists():
                    continue
                r = read_result(p)
                s, a = r.summary, r.attrs
                block = 90 * float(a["timestep"])  # 90 steps per solve (resolved update_every)
                row = {"medium": m, "density_ratio": spec["density_ratio"], "shields": th, "seed": seed,
                       "fluid_window": w, "window_time": w * block, "start_from_shields": spec["start_shields"],
                       "t_steady": float(s["t_steady"]), "t_end": float(s["t_end"]), "status": a["status"],
                       "q_sat_plateau": bool(a.get("q_sat_plateau", False)),
                       "q_sat_correlation_time": float(a.get("q_sat_correlation_time", math.nan)),
                       "hop_time": hop_time(r), "stopped": stopped(r), **fixed_window(r, FIXED_FROM[m])}
                for f in FIELDS:
                    row[f] = float(s[f])
                    row[f + "_err"] = float(s.get(f + "_err", math.nan))
                row["git_commit"] = a["git_commit"]
                row["created"] = a["created"]
                rows.append(row)
    if csv_path is not None and rows:
        write_csv(csv_path, rows, "one row per run")
    return rows


def _mean_err(values, errors) -> tuple[float, float, float]:
    """Mean over beds, its error (the larger of the runs' own errors combined and the
    bed-to-bed spread, std/sqrt(n); the spread alone where a run has no error), and the spread."""
    v, e = np.asarray(values, float), np.asarray(errors, float)
    n = len(v)
    spread = float(np.std(v, ddof=1) / math.sqrt(n)) if n > 1 else math.nan
    own = float(math.sqrt(np.sum(e ** 2)) / n)
    err = spread if math.isnan(own) else (own if math.isnan(spread) else max(own, spread))
    return float(np.mean(v)), err, spread


def compare(rows: list[dict]) -> list[dict]:
    """Per medium, Shields number and window: the mean over beds of each field, and its
    difference from the default window (1 block) on the same beds (paired by seed); once over
    every run (``runs = all``) and once over the runs whose flux did not stop (``moving``)."""
    out = []
    keys = sorted({(r["medium"], r["shields"]) for r in rows})
    for (m, th), which in itertools.product(keys, ("all", "moving")):
        sub = [r for r in rows if r["medium"] == m and r["shields"] == th and (which == "all" or not r["stopped"])]
        base = {r["seed"]: r for r in sub if r["fluid_window"] == 1}
        for w in sorted({r["fluid_window"] for r in sub}):
            runs = [r for r in sub if r["fluid_window"] == w]
            row = {"medium": m, "shields": th, "runs": which, "fluid_window": w, "window_time": runs[0]["window_time"],
                   "seeds": " ".join(str(r["seed"]) for r in runs),
                   "stopped": sum(r["stopped"] for r in rows if r["medium"] == m and r["shields"] == th
                                  and r["fluid_window"] == w),
                   "hop_time": float(np.nanmean([r["hop_time"] for r in runs])),
                   "plateau": " ".join("y" if r["q_sat_plateau"] else "n" for r in runs)}
            for f in COMPARED:
                row[f], row[f + "_err"], _ = _mean_err([r[f] for r in runs], [r[f + "_err"] for r in runs])
                paired = [(r, base[r["seed"]]) for r in runs if r["seed"] in base]
                if w != 1 and paired:
                    d, e, _ = _mean_err([a[f] - b[f] for a, b in paired],
                                        [math.hypot(a[f + "_err"], b[f + "_err"]) for a, b in paired])
                    ref = float(np.mean([b[f] for _, b in paired]))
                    row[f + "_diff_pct"], row[f + "_diff_pct_err"] = 100 * d / ref, 100 * e / ref
                else:
                    row[f + "_diff_pct"], row[f + "_diff_pct_err"] = math.nan, math.nan
            out.append(row)
    return out


def write_csv(path: Path, rows: list[dict], what: str, commits=()) -> None:
    commits = {r.get("git_commit", "") for r in rows} | set(commits)
    measured.write_csv(path, rows, "window.py", what, commits,
                       f"box {LENGTH:g} d x 1 d; window_time = fluid_window x one solve interval (sqrt(d/g))")


def main(argv=None) -> None:
    global LENGTH
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=["run", "summary"])
    ap.add_argument("--out", type=Path, required=True, help="directory of the runs (never committed)")
    ap.add_argument("--jobs", type=int, default=2, help="concurrent runs (default 2)")
    ap.add_argument("--csv", type=Path, help="table of the runs to write")
    ap.add_argument("--compare", type=Path, help="table of the windows compared to write")
    ap.add_argument("--length", type=float, default=LENGTH,
                    help=f"box length in d, one of {sorted(PLANS)} (default {LENGTH:g}); each has its plan (PLANS)")
    ap.add_argument("--fixed-from", action="append", default=[], metavar="MEDIUM=T",
                    help="start of the common window of a medium (sqrt(d/g)), instead of FIXED_FROM")
    a = ap.parse_args(argv)
    if a.length not in PLANS:
        sys.exit(f"--length {a.length:g}: no plan for that box; one of {sorted(PLANS)}")
    LENGTH = a.length
    for item in a.fixed_from:
        medium, _, t0 = item.partition("=")
        if medium not in FIXED_FROM:
            sys.exit(f"--fixed-from {item!r}: medium must be one of {sorted(FIXED_FROM)}")
        FIXED_FROM[medium] = float(t0)
    if a.what == "run":
        run_all(a.out, a.jobs)
    rows = summarize(a.out, a.csv)
    for row in rows:
        print(f"{row['medium']:5s} Theta={row['shields']:<5g} seed={row['seed']} window={row['fluid_window']:<4g}"
              f" ({row['window_time']:5.1f}) q={row['q_sat']:.4g}+-{row['q_sat_err']:.2g}"
              f"{'' if row['q_sat_plateau'] else '(no plateau)'} u={row['u_bar']:.4g}+-{row['u_bar_err']:.2g}"
              f" lambda={row['lambda']:.4g} n={row['n']:.3g}+-{row['n_err']:.2g} T_hop={row['hop_time']:.3g}"
              f" [{row['status']}, t={row['t_steady']:.0f}-{row['t_end']:.0f}]")
    table = compare(rows) if rows else []
    if a.compare is not None and table:
        write_csv(a.compare, table, "mean over beds per window; *_diff_pct: paired difference from window 1",
                  {r["git_commit"] for r in rows})
    for c in table:
        print(f"{c['medium']:5s} Theta={c['shields']:<5g} {c['runs']:6s} window={c['fluid_window']:<4g} "
              f"({c['window_time']:5.1f}, T_hop {c['hop_time']:.2g}) seeds {c['seeds']} stopped {c['stopped']}: "
              + "  ".join(f"{f}={c[f]:.4g}+-{c[f + '_err']:.2g} ({c[f + '_diff_pct']:+.1f}+-{c[f + '_diff_pct_err']:.1f}%)"
                          for f in COMPARED))


if __name__ == "__main__":
    main()
