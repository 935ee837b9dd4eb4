#!/usr/bin/env python3
"""The threshold at s = 2 with and without the turbulent fluctuations.

The sweep ``reproduce/fluct/threshold.toml`` walks the moving branch down from Θ = 0.3 on
three beds, each walk once with the fix's fluctuations and once without (100 d boxes, the
quick campaign's short runs).  Two measures of Θ_d per setting:

- where the walk stops: on each bed, the lowest Θ that still transports (n A >= 1 moving
  grains, sedtrans.paper.MIN_MOVING_GRAINS) and the next one down, which does not; the
  threshold is bracketed by them, and the beds' spread is the error;
- the joint fit of Eq. 40 (Θ_d, μ_d and μ_s together, sedtrans.paper.threshold) to every
  transporting run of the three beds.

    python tools/fluct_threshold.py run --out DIR        # the sweep (resumable; 42 runs of 300 sqrt(d/g))
    python tools/fluct_threshold.py collect --out DIR    # reproduce/fluct/threshold-runs.csv
    python tools/fluct_threshold.py summary              # reproduce/fluct/threshold.csv from that
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

import measured

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_DIR = ROOT / "reproduce" / "fluct"
SPEC = DEFAULT_DIR / "threshold.toml"
DENSITY_RATIO = 2.0  # the sweep's (threshold.toml)
COLUMNS = ("seed", "fluctuations", "shields", "q_sat", "q_sat_err", "n", "n_err", "phi_bed", "length", "width",
           "walk_order", "status")


def run(out: Path) -> None:
    cmd = [sys.executable, "-m", "sedtrans.cli", "sweep", str(SPEC), "--cores", "1", "--no-progress", "--out", str(out)]
    print(" ".join(cmd[2:]))
    subprocess.run(cmd, check=True)


def collect(out: Path, directory: Path) -> None:
    from sedtrans.results import read_sweep
    t = read_sweep(Path(out) / "sweep.h5")
    def value(c, v):
        if c == "fluctuations":  # a text column of the table: "True" or "False"
            return {"True": True, "False": False}[str(v)]
        return v.item() if hasattr(v, "item") else v
    rows = [{c: value(c, t[c][i]) for c in COLUMNS} for i in range(len(t))]
    commits = {str(t.result(i).attrs.get("git_commit", ""))[:10] for i in np.nonzero(t.finished)[0]}
    measured.write_csv(directory / "threshold-runs.csv", rows, "fluct_threshold.py",
                       "one row per run of reproduce/fluct/threshold.toml: q_sat (d sqrt((s-1) g d)), n (1/d^2)",
                       commits, "box 100 d x 1 d")


def summary(directory: Path) -> list[dict]:
    from sedtrans import paper
    from sedtrans.results import SweepTable
    raw = measured.read_csv(directory / "threshold-runs.csv")
    rows = [{k: (v == "True" if k == "fluctuations" else v if k == "status" else float(v)) for k, v in r.items()}
            for r in raw if r["status"] == "steady"]
    out = []
    for fluct in (False, True):
        runs = [r for r in rows if r["fluctuations"] == fluct]
        brackets = []
        for seed in sorted({r["seed"] for r in runs}):
            walk = sorted((r for r in runs if r["seed"] == seed), key=lambda r: -r["shields"])
            moving = [r["n"] * r["length"] * r["width"] >= paper.MIN_MOVING_GRAINS for r in walk]
            stop = next((i for i, m in enumerate(moving) if not m), None)
            if stop is None or stop == 0:
                brackets.append((seed, np.nan, np.nan))  # never stopped on the grid, or never moved
            else:
                brackets.append((seed, walk[stop]["shields"], walk[stop - 1]["shields"]))
        mids = np.array([(lo + hi) / 2 for _, lo, hi in brackets])
        ok = np.isfinite(mids)
        transport = [r for r in runs if r["n"] * r["length"] * r["width"] >= paper.MIN_MOVING_GRAINS]
        columns = {k: np.array([r[k] for r in transport]) for k in ("shields", "q_sat", "q_sat_err", "phi_bed")}
        table = SweepTable(directory / "threshold-runs.csv", {**columns, "transport": np.ones(len(transport), bool)},
                           {})
        fit = paper.threshold(table, DENSITY_RATIO) if transport else None
        out.append({"fluctuations": fluct, "beds": len(brackets),
                    "brackets": " ".join(f"{lo:g}-{hi:g}" for _, lo, hi in brackets),
                    "theta_stop": float(np.mean(mids[ok])) if ok.any() else np.nan,
                    "theta_stop_err": float(np.std(mids[ok], ddof=1) / np.sqrt(ok.sum())) if ok.sum() > 1 else np.nan,
                    "theta_d_fit": fit.values["shields_threshold"] if fit else np.nan,
                    "theta_d_fit_err": fit.errors["shields_threshold"] if fit else np.nan,
                    "fit_runs": len(transport), "fit_note": (fit.reason or "ok") if fit else "no transporting run",
                    "q_at_0.3": float(np.mean([r["q_sat"] for r in runs if r["shields"] == 0.3])),
                    "q_at_0.2": float(np.mean([r["q_sat"] for r in runs if r["shields"] == 0.2]))})
    return out


def main(argv=None) -> None:
    a = measured.parse_args(__doc__, ["run", "collect", "summary"], DEFAULT_DIR, argv)
    if a.what == "run":
        run(a.out)
        return
    if a.what == "collect":
        collect(a.out, a.dir)
    rows = summary(a.dir)
    measured.write_csv(a.dir / "threshold.csv", rows, "fluct_threshold.py",
                       "per setting: where each bed's walk stops (the lowest transporting Theta and the next one "
                       "down), their midpoints' mean and standard error over the beds, and the joint Eq. 40 fit")
    for r in rows:
        print(r)


if __name__ == "__main__":
    main()
