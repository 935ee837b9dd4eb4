#!/usr/bin/env python3
"""Suspension against the Rouse profile: fine grains lifted by the turbulent fluctuations.

Rouse (1937): where the grains are dilute, one size, steady on average and the turbulence is
the clear fluid's, their settling w_s c balances the turbulent diffusion K dc/dz with
K = kappa u_* z/Sc in a constant-stress layer, so c ~ z^-P with P = Sc w_s/(kappa u_*)
(sedtrans.suspension).  The runs: s = 2, R_e = 10 (w_s = 0.345 sqrt(g d) in still fluid, Eqs.
3-4), Theta = 1 and 0.5 (u_* = 1 and 0.707 sqrt(g d): P = 0.86 and 1.22 at Sc = 1), the
fix's fluctuations on (their default constants, Sc = 1), a 100 d x 1 d planar box whose column
(and lid: Scene.lid, fix rans/column's keyword lid) is 60 d high, 700 sqrt(d/g), averaged
over the last 400 (the column fills in H/w_s ~ 170 sqrt(d/g)).

    python tools/rouse.py run --out DIR            # the sweep (resumable; ~1 h of one core)
    python tools/rouse.py collect --out DIR        # reproduce/suspension/{profiles,fits}.csv
    python tools/rouse.py fit                      # fits.csv again from profiles.csv
    python tools/rouse.py tracers                  # tracers.csv: the model's own tracers, same w_s and u_*
    python tools/rouse.py plot                     # reproduce/suspension/rouse.png

``collect`` reads each run's result (time-averaged profiles) and its segments (the grain
profile records, for the blocks), and writes ``profiles.csv``: per case and height bin the
concentration of grain centres (the whole window and each of ``BLOCKS`` blocks of it), the
fluid's phi and tau_f, the mixing length, and whether the bin meets Rouse's assumptions
(sedtrans.suspension.rouse_range, below the lid's last diameter).  ``fit`` reads only that
file: the Rouse number fitted over those bins in ``LOG_BINS`` log-spaced bins, its error from
the spread of the blocks' fits (and the fit's own), beside P of the still-fluid w_s.
"""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np

import measured

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_DIR = ROOT / "reproduce" / "suspension"
SHIELDS = (1.0, 0.5, 0.3)
#: fluctuation seeds (the same bed): the runs of a case are averaged, their spread its error
SEEDS = (1, 2)
#: the sweep: the scene's fixed parameters and the run control (sedtrans sweep's options)
SCENE = {"density_ratio": 2, "length": 100, "height": 60, "fluctuations": "true", "lid": "true"}
CONTROL = ["--max-time", "1000", "--min-transient", "300", "--average-time", "700", "--min-average-time", "0",
           "--target-error", "1e-6", "--profile-interval", "1", "--snapshot-interval", "50"]
#: the averaging window cut into this many blocks of 100 sqrt(d/g) for the fit's spread
BLOCKS = 4
#: log-spaced bins the fitted range is gathered into (the records' 0.1 d bins are too noisy
#: for ln c where the grains are few)
LOG_BINS = 16
#: the bins closer than this to the lid are left out of the fit (d): a centre there is
#: within a radius of the lid (its reflection plane)
LID_MARGIN = 1.0


def run(out: Path) -> None:
    cmd = [sys.executable, "-m", "sedtrans.cli", "sweep", "--grid", "shields=" + ",".join(map(str, SHIELDS)),
           "--grid", "fluctuation_seed=" + ",".join(map(str, SEEDS)),
           *(a for k, v in SCENE.items() for a in ("--param", f"{k}={v}")), *CONTROL, "--cores", "1",
           "--no-progress", "--out", str(out)]
    print(" ".join(cmd[2:]))
    subprocess.run(cmd, check=True)


def _records(scene_dir: Path):
    """The run's grain-profile records, each once: steps and the volume of grain centres per bin
    (count x per-grain mean volume: sedtrans.analysis.time_averaged_bin_sums)."""
    parts = [np.load(p) for p in sorted(scene_dir.glob("segments/*/data.npz"))]
    parts = [d for d in parts if "gp_steps" in d.files and len(d["gp_steps"])]
    steps = np.concatenate([d["gp_steps"] for d in parts])
    vol = np.vstack([d["gp_count"] * d["gp_volume"] for d in parts])
    _, first = np.unique(steps, return_index=True)  # a record on a segment boundary once
    return steps[first], vol[first]


def collect(out: Path, directory: Path) -> None:
    from sedtrans.analysis import terminal_velocity
    from sedtrans.column import ColumnParams
    from sedtrans.export import scene_of
    from sedtrans.results import read_result
    from sedtrans.suspension import PHI_MAX, rouse_range
    rows, commits = [], set()
    for res_path in sorted(Path(out).glob("scenes/*/result.h5")):
        res = read_result(res_path)
        scene = scene_of(res)
        commits.add(str(res.attrs.get("git_commit", "")))
        g, f = res.grain_profiles, res.profiles
        zg, zf = np.asarray(g["z"]), np.asarray(f["z"])
        area, width = scene.length * scene.width, float(zg[1] - zg[0])
        steps, vol = _records(res_path.parent)
        # the result's heights are from the bed surface, z_reference: the lid (the column top,
        # Scene.lid) in that frame
        lid = scene.box_height - float(res.attrs["z_reference"])
        # blocks of the averaging window (a record averages the profile interval before it)
        t = steps * scene.resolved.timestep
        edges = np.linspace(float(res.summary["t_steady"]), float(res.summary["t_end"]), BLOCKS + 1)
        blocks = [vol[(t > a) & (t <= b)].mean(axis=0) / (area * width) for a, b in zip(edges[:-1], edges[1:])]
        phi_f, tau_f, ell = (np.interp(zg, zf, np.asarray(f[k])) for k in ("phi", "tau_f", "ell"))
        # the turbulence is the clear fluid's: the fluid carries (nearly) all of rho_f u_*^2 =
        # Theta (tau_f in (rho_p - rho_f) g d), below the lid's last diameter
        clear = rouse_range(np.zeros_like(phi_f), tau_f, scene.shields) & (zg > 0) & (zg < lid - LID_MARGIN)
        dilute = rouse_range(phi_f, tau_f, scene.shields, PHI_MAX)
        # K = nu_t = kappa u_t (z - z_o) there: the log law's origin z_o from the column's own
        # mixing length, l = kappa (z - z_o)
        origin = float(np.median(zg[clear] - ell[clear] / ColumnParams.kappa)) if clear.any() else math.nan
        ws = terminal_velocity(scene.density_ratio, scene.viscosity)
        c = np.asarray(g["phi_centres"])
        for k in range(len(zg)):
            rows.append({"shields": scene.shields, "seed": scene.fluctuation_seed, "ustar": scene.shear_velocity,
                         "w_s": ws, "lid": lid, "origin": origin,
                         "t_steady": float(res.summary["t_steady"]), "t_end": float(res.summary["t_end"]),
                         "z": float(zg[k]), "c": float(c[k]), **{f"c_block{j}": float(b[k]) for j, b in enumerate(blocks)},
                         "phi_fluid": float(phi_f[k]), "tau_f": float(tau_f[k]), "ell": float(ell[k]),
                         "clear": int(clear[k]), "rouse": int(clear[k] and dilute[k])})
    if not rows:
        sys.exit(f"no finished run in {out}")
    measured.write_csv(directory / "profiles.csv", rows, "rouse.py",
                       "per run and 0.1 d bin: the concentration of grain centres (volume per volume) over the "
                       "window and each block, the fluid's phi, tau_f ((rho_p - rho_f) g d) and mixing length (d); "
                       "z from the bed surface (d), origin the log law's (l = kappa (z - origin)); clear 1 where the "
                       "fluid carries the stress (below the lid), rouse 1 where the grains are dilute there too",
                       commits, "box 100 d x 1 d, column and lid 60 d")


def read_csv(path: Path) -> list[dict]:
    """A table of this tool, numbers as floats (the other columns as written)."""
    def value(v: str):
        try:
            return float(v)
        except ValueError:
            return v
    return [{k: value(v) for k, v in r.items()} for r in measured.read_csv(path)]


def _log_binned(z, c, lo, hi):
    """c averaged in LOG_BINS log-spaced bins of [lo, hi] (a plain mean of the records' equal-width
    bins: their volume-weighted mean); the bins' mean heights and means."""
    edges = np.geomspace(lo, hi, LOG_BINS + 1)
    idx = np.clip(np.digitize(z, edges) - 1, 0, LOG_BINS - 1)
    keep = [(idx == j) for j in range(LOG_BINS) if np.any(idx == j)]
    return np.array([z[m].mean() for m in keep]), np.array([c[m].mean() for m in keep])


#: fewest bins of the records, and the least span in z (a ratio), for a Rouse fit
MIN_BINS, MIN_SPAN = 20, 2.0
#: the fit starts this far above the log law's origin (d): above the bed-load layer, whose
#: grains hop and roll instead of being carried by eddies (its mean height z_bar is 0.5-1.6 d
#: at s = 2, Theta = 0.2-0.3: the water walk of reproduce/fluct)
Z_MIN = 5.0
#: and ends below the first log bin holding fewer grain centres than this on average (the
#: mean of a bin that is mostly empty is a few grains' visits, and ln c of it is biased)
MIN_GRAINS = 1.0
#: the box's bed area (d^2: SCENE's length x 1 d) and a grain's volume (d^3, the mean diameter)
AREA, GRAIN_VOLUME = 100.0, math.pi / 6.0


def _resolved_top(z, c, lo, hi) -> float:
    """The top of [lo, hi] below the first log bin whose mean count of grain centres is under
    MIN_GRAINS (c x AREA x the bin's height / GRAIN_VOLUME)."""
    edges = np.geomspace(lo, hi, LOG_BINS + 1)
    idx = np.clip(np.digitize(z, edges) - 1, 0, LOG_BINS - 1)
    for j in range(LOG_BINS):
        m = idx == j
        if not m.any() or c[m].mean() * AREA * (edges[j + 1] - edges[j]) / GRAIN_VOLUME < MIN_GRAINS:
            return float(edges[j])
    return hi


def fit(directory: Path) -> list[dict]:
    from sedtrans.column import ColumnParams
    from sedtrans.suspension import PHI_MAX, fit_rouse, rouse_exponent
    rows = read_csv(directory / "profiles.csv")
    out = []
    for theta in sorted({r["shields"] for r in rows}, reverse=True):
        case = [r for r in rows if r["shields"] == theta]
        dilute = [r for r in case if r["rouse"] == 1]
        zd = np.array([r["z"] - r["origin"] for r in dilute])
        in_rouse = len(dilute) >= MIN_BINS and zd.max() / zd.min() >= MIN_SPAN
        # outside Rouse's dilute limit the same fit is made where the fluid carries the stress, and
        # said so
        used = dilute if in_rouse else [r for r in case if r["clear"] == 1]
        used = [r for r in used if r["z"] - r["origin"] >= Z_MIN]
        z = np.array([r["z"] - r["origin"] for r in used])
        lo = float(z.min())
        # the seeds' runs together: a bin of each at about the same height
        hi = _resolved_top(z, np.array([r["c"] for r in used]), lo, float(z.max()))
        used = [r for r, zz in zip(used, z) if zz <= hi]
        z = z[z <= hi]
        seeds = sorted({r["seed"] for r in used})
        r0 = case[0]
        predicted = float(rouse_exponent(r0["w_s"], r0["ustar"], ColumnParams.kappa))
        row = {"shields": theta, "ustar": r0["ustar"], "w_s": r0["w_s"], "seeds": len({r["seed"] for r in case}),
               "range": "rouse" if in_rouse else
               f"not dilute (phi up to {max(r['phi_fluid'] for r in used):.2g} > {PHI_MAX:g})" if used else "",
               "P_rouse": predicted}
        if hi / lo < MIN_SPAN:
            out.append({**row, "range": f"not resolved: fewer than {MIN_GRAINS:g} grain on average per log bin above "
                                        f"z = {hi:.3g} d, {Z_MIN:g} d above the log law's origin being the lowest "
                                        "fitted (the suspension of this box is too thin)", "z_lo": lo, "z_hi": hi})
            continue

        def fit_of(key, sel=lambda r: True):
            pick = [(zz, r[key]) for zz, r in zip(z, used) if sel(r)]
            return fit_rouse(*_log_binned(np.array([p[0] for p in pick]), np.array([p[1] for p in pick]), lo, hi))

        whole = fit_of("c")
        # the same fit with heights from the bed surface instead of the log law's origin
        zs = np.array([r["z"] for r in used])
        surface = fit_rouse(*_log_binned(zs, np.array([r["c"] for r in used]), float(zs.min()), float(zs.max())))
        parts = [fit_of(f"c_block{j}", lambda r, s=s: r["seed"] == s) for s in seeds for j in range(BLOCKS)]
        p_blocks = np.array([p.values["exponent"] for p in parts])
        spread = float(np.std(p_blocks, ddof=1) / math.sqrt(len(p_blocks)))
        err = max(spread, whole.errors["exponent"])
        phi_top = max(r["phi_fluid"] for r in used)
        out.append({**row, "P_fit": whole.values["exponent"], "P_err": err, "P_err_blocks": spread,
                    "P_err_fit": whole.errors["exponent"], "P_blocks": " ".join(f"{p:.3f}" for p in p_blocks),
                    "P_fit_from_surface": surface.values["exponent"],
                    "ratio": whole.values["exponent"] / predicted,
                    "sigma": (whole.values["exponent"] - predicted) / err,
                    "z_lo": lo, "z_hi": hi, "origin": float(np.mean([r["origin"] for r in used])), "lid": r0["lid"],
                    "phi_max_in_range": phi_top, "c_at_z_lo": whole.values["reference_concentration"],
                    "chi2_red": whole.chi2_red, "window": f"{r0['t_steady']:g}-{r0['t_end']:g}"})
    # a case not fitted has every column, NaN where it has no value
    return [{k: r.get(k, math.nan) for k in FIT_COLUMNS} for r in out]


#: the columns of fits.csv
FIT_COLUMNS = ("shields", "ustar", "w_s", "seeds", "range", "P_rouse", "P_fit", "P_err", "P_err_blocks", "P_err_fit",
               "P_blocks", "P_fit_from_surface", "ratio", "sigma", "z_lo", "z_hi", "origin", "lid",
               "phi_max_in_range", "c_at_z_lo", "chi2_red", "window")


#: the model's own tracers: a pure log layer (u_t = u_*, du/dz = u_*/(kappa z)) between
#: reflecting walls at TRACER_WALLS (d), TRACER_COUNT tracers settling at w_s, steps of
#: TRACER_DT for TRACER_TIME (sqrt(d/g)), heights gathered every 100 steps after the first
#: quarter
TRACER_WALLS, TRACER_COUNT, TRACER_DT, TRACER_TIME = (1.0, 50.0), 4000, 0.05, 2000.0


def tracers(directory: Path) -> list[dict]:
    """The fluctuation model's own tracers (sedtrans.fluct.tracer_walk: no inertia, no drag
    law, no collisions) settling at each case's w_s under its u_*: the Rouse number their
    steady profile has, fitted over 3-45 d with Poisson weights (an error that ignores the
    samples' correlation), beside w_s/(kappa u_*).  What the random-flight model gives when
    the grains' own dynamics are taken away."""
    from sedtrans.column import ColumnParams
    from sedtrans.fluct import FluctProfile, tracer_walk
    from sedtrans.suspension import fit_rouse, rouse_exponent
    kappa = ColumnParams.kappa
    cases = {(f["shields"], f["ustar"], f["w_s"]) for f in read_csv(directory / "fits.csv")}
    out = []
    for theta, ustar, ws in sorted(cases, reverse=True):
        nodes = np.geomspace(0.2, 60.0, 400)
        fp = FluctProfile.from_nodes(nodes, np.full_like(nodes, ustar), ustar / (kappa * nodes))
        z = np.random.default_rng(1).uniform(2.0, 48.0, TRACER_COUNT)
        eta, index, heights = None, 1, []
        blocks = int(TRACER_TIME / (100 * TRACER_DT))
        for b in range(blocks):
            z, eta = tracer_walk(fp, z, TRACER_DT, 100, 11, eta=eta, first_index=index, settling_velocity=ws,
                                 walls=TRACER_WALLS)
            index += 100
            if b >= blocks // 4:
                heights.append(z.copy())
        counts, edges = np.histogram(np.concatenate(heights), bins=np.geomspace(*TRACER_WALLS, 41))
        mid = np.sqrt(edges[1:] * edges[:-1])
        sel = (mid > 3.0) & (mid < 45.0)
        f = fit_rouse(mid[sel], counts[sel] / np.diff(edges)[sel], counts=counts[sel])
        predicted = float(rouse_exponent(ws, ustar, kappa))
        out.append({"shields": theta, "ustar": ustar, "w_s": ws, "P_rouse": predicted,
                    "P_tracers": f.values["exponent"], "P_tracers_err": f.errors["exponent"],
                    "ratio": f.values["exponent"] / predicted})
    return out


def plot(directory: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sedtrans.suspension import rouse_profile
    rows, fits = read_csv(directory / "profiles.csv"), read_csv(directory / "fits.csv")
    fig, ax = plt.subplots(figsize=(4.6, 3.6))
    for f, colour in zip(fits, ("C0", "C1", "C2")):
        case = [r for r in rows if r["shields"] == f["shields"] and r["z"] - r["origin"] > 0.5 and r["c"] > 0]
        z, c = np.array([r["z"] - r["origin"] for r in case]), np.array([r["c"] for r in case])
        zb, cb = _log_binned(z, c, float(z.min()), float(z.max()))
        fitted = f"P fitted {f['P_fit']:.2f}" if math.isfinite(f["P_fit"]) else "not fitted"
        ax.loglog(zb, cb, "o", ms=3, color=colour, label=f"Theta = {f['shields']:g}: {fitted}")
        if not math.isfinite(f["P_fit"]):
            continue
        zz = np.geomspace(f["z_lo"], f["z_hi"], 50)
        ax.loglog(zz, rouse_profile(zz, f["z_lo"], f["c_at_z_lo"], f["P_rouse"]), "-", color=colour, lw=1,
                  label=f"Rouse, P = w_s/(kappa u_*) = {f['P_rouse']:.2f}")
        ax.axvspan(f["z_lo"], f["z_hi"], color=colour, alpha=0.06)
    ax.set_xlabel("z - z_o, above the log law's origin (d)")
    ax.set_ylabel("concentration of grain centres")
    ax.legend(fontsize=6)
    fig.tight_layout()
    out = directory / "rouse.png"
    fig.savefig(out, dpi=80)
    return out


def main(argv=None) -> None:
    a = measured.parse_args(__doc__, ["run", "collect", "fit", "tracers", "plot"], DEFAULT_DIR, argv)
    if a.what == "run":
        run(a.out)
        return
    if a.what == "plot":
        print(plot(a.dir))
        return
    if a.what == "tracers":
        rows = tracers(a.dir)
        measured.write_csv(a.dir / "tracers.csv", rows, "rouse.py",
                           "per case: the Rouse number of the fluctuation model's own settling tracers in a log layer "
                           "(tools/rouse.py tracers) against w_s/(kappa u_*)")
        for r in rows:
            print(r)
        return
    if a.what == "collect":
        collect(a.out, a.dir)
    fits = fit(a.dir)
    measured.write_csv(a.dir / "fits.csv", fits, "rouse.py",
                       "per case: the Rouse number fitted to c(z) over the bins where Rouse's assumptions hold "
                       "(z - z_o above the log law's origin, d), against P = w_s/(kappa u_*) of the still-fluid w_s (Eqs. 3-4)",
                       notes="error: the larger of the blocks' spread and the fit's own")
    for f in fits:
        if not math.isfinite(f["P_fit"]):
            print(f"Theta={f['shields']:g} P_rouse={f['P_rouse']:.3f}: {f['range']}")
            continue
        print(f"Theta={f['shields']:g} P_fit={f['P_fit']:.3f}+-{f['P_err']:.2g} (blocks {f['P_blocks']}) "
              f"P_rouse={f['P_rouse']:.3f} ratio={f['ratio']:.3f} ({f['sigma']:.1f} sigma) over z={f['z_lo']:.2f}-"
              f"{f['z_hi']:.2f} d (lid {f['lid']:.1f}), phi<={f['phi_max_in_range']:.2g}")


if __name__ == "__main__":
    main()
