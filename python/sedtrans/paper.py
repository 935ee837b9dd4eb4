"""The paper's results measured on a campaign store (Figs. 1-14, issue 10).

A *store* is a directory of sweeps (:func:`sedtrans.results.read_store`), named as in
``reproduce/quick`` and ``reproduce/full``: ``water`` (s = 2), ``air`` (s = 2000),
``density-s<S>`` (the density-ratio series) and ``exchange`` (snapshots for the
exchange time).  The functions here gather the runs of a store by density ratio,
call :mod:`sedtrans.analysis` and return numbers; :mod:`sedtrans.figures` draws them
and :mod:`sedtrans.reproduce` tabulates them against the paper's values
(:data:`PAPER`) with a verdict computed from the numbers (:func:`verdict`).

Rules used throughout (each stated where it is used):
- the *moving* branch of a walk (``down``, or runs outside a walk) carries the
  curves; the ``up`` branch (from rest) only shows hysteresis;
- a run transports when Eq. 32 counts at least one moving grain in its box;
- Θ_d is the zero of the line of Fig. 5 through the four lowest transporting runs:
  q_sat/√Θ against Θ for s ≤ 10 (Eq. 41's form), q_sat against Θ above (Eq. 46's);
- a quantity "at Θ = 2 Θ_d" (Fig. 8) is the run nearest √(Θ/Θ_d) = √2.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import analysis, column
from .column import ColumnGrid, Column, clear_fluid_profile, drag_linearised
from .results import SweepTable, read_store
from .paths import repo_root
from .units import viscosity

__all__ = ["PAPER", "Headline", "verdict", "default_store", "load", "by_density_ratio", "moving", "threshold",
           "smooth_wall", "static_bed_roughness", "flux_curves", "transport_layers", "friction", "roughness",
           "run_roughness", "exchange", "headlines", "setup", "BED_LOAD_MAX_S", "MIN_MOVING_GRAINS", "TOLERANCE",
           "NEAR_THRESHOLD_POINTS"]

#: Density ratios up to this use the bed-load form of Fig. 5a for Θ_d (the paper: the
#: bed-load properties hold for s ≲ 10, Sec. VI).
BED_LOAD_MAX_S = 10.0
#: A run transports when Eq. 32 counts at least this many moving grains in its box (n A):
#: a bed at rest creeps with n A of 0.02-0.05 (the quick trial: s = 200 at Θ = 0.05, s = 20
#: at 0.06, s = 2000 at 0.006), a small but positive q_sat that is not transport.
MIN_MOVING_GRAINS = 1.0

#: The paper's headline values (issue 10, item 5), with where they are stated.
PAPER = {
    "rc_vs_van_driest": (0.0, "Fig. 1: Eq. 20 with R_c = 7 matches van Driest (R_vD = 26) 'quantitatively'"),
    "z0_smooth": (0.1, "Sec. II.D.1: z0 = 0.1 nu/u_* over a smooth wall (Fig. 2, small d u_*/nu)"),
    "z0_rough": (0.2, "Sec. II.D.2: z0 converges to about d/5 for large d u_*/nu (Fig. 2)"),
    "exponent_water": (1.5, "Fig. 5a: q_sat ~ Theta^(3/2) in water"),
    "exponent_air": (1.0, "Fig. 5b: q_sat ~ Theta in air"),
    "threshold_water": (0.12, "Sec. III.B: Theta_d = 0.12 at s = 2"),
    "threshold_air": (0.004, "Sec. III.B: Theta_d = 0.004 at s = 2000"),
    "threshold_trend": (-0.49, "Fig. 6: Theta_d falls with s (the exponent of the power law through 0.12 at s = 2 "
                               "and 0.004 at 2000)"),
    "lambda_water_min": (0.5, "Sec. III.C: lambda from about d/2 ..."),
    "lambda_water_max": (1.0, "... to d in water"),
    "lambda_air": (50.0, "Sec. III.C: lambda about 50 d in air, roughly independent of u_*"),
    "lambda_exponent": (1.0, "Fig. 8: lambda proportional to (rho_p/rho_f) d at large s"),
    "focal_air": (1.0, "Figs. 10b-11: a focal point in air (Eq. 47)"),
    "focal_water": (0.0, "Figs. 10a-11: no focal point in bed load"),
    "mu_d_water": (1.0, "Fig. 12: mu_d = 1 (Eq. 39)"),
    "mu_d_air": (1.0, "Fig. 12: mu_d = 1 in saltation too"),
    "u_slope_water": (1.0, "Fig. 13: u_bar linear in sqrt(Theta/Theta_d) in water (Eq. 38): a slope > 0"),
    "u_change_air": (0.0, "Fig. 13: u_bar roughly constant in air (Eq. 45)"),
    "mu_ratio": (6.0, "Sec. IV.C.2: mu_s = 6 mu_d"),
    "exchange_time": (70.0, "Fig. 14c: T_ex = 70 sqrt(d/g)"),
    "exchange_over_saturation": (10.0, "Sec. V.B: T_ex at least an order of magnitude above T_sat (Eq. 51)"),
}

#: Relative tolerance of each comparison: our value agrees when the paper's lies within
#: max(2 sigma, tolerance x paper) of it.  Thresholds and friction coefficients are read
#: off fits the paper does not detail (30-50%); exponents are asymptotic claims over a
#: finite range (0.2 absolute).
TOLERANCE = {"z0_smooth": 0.3, "z0_rough": 0.5, "exponent_water": 0.15, "exponent_air": 0.2,
             "threshold_water": 0.3, "threshold_air": 0.5, "threshold_trend": 0.3, "lambda_air": 0.5,
             "lambda_exponent": 0.2, "mu_d_water": 0.5, "mu_d_air": 0.5, "mu_ratio": 0.5, "exchange_time": 0.5}


@dataclass
class Headline:
    """One row of REPRODUCTION.md: the paper's value, ours, how it was measured, the verdict."""

    key: str
    figure: str
    what: str
    paper: float
    ours: float
    error: float
    setup: str
    verdict: str
    note: str = ""
    paper_text: str = ""   # the paper's claim when it is not a number ("> 0", "none", ...)


def verdict(ours: float, error: float, paper: float, tolerance: float | None = None, *, at_least: bool = False,
            reason: str = "") -> str:
    """A one-line verdict from the numbers alone.

    ``agrees`` when |ours − paper| ≤ max(2 σ, tolerance × |paper|) (or, with
    ``at_least``, ours ≥ paper − 2σ); otherwise ``differs`` with the ratio and the
    distance in σ; ``not measured`` with the reason when ours is NaN.
    """
    if not np.isfinite(ours):
        return f"not measured: {reason or 'no value'}"
    err = error if np.isfinite(error) else 0.0
    if at_least:
        ok = ours >= paper - 2 * err
        return (f"agrees: {ours:.3g} >= {paper:.3g}" if ok else
                f"differs: {ours:.3g} < {paper:.3g}" + (f" by {(paper - ours) / err:.1f} sigma" if err > 0 else ""))
    band = max(2 * err, (tolerance or 0.0) * abs(paper))
    if abs(ours - paper) <= band:
        return f"agrees (within {band:.2g}: " + (f"2 sigma" if band == 2 * err else f"{tolerance:.0%}") + ")"
    ratio = f"ours/paper = {ours / paper:.2f}" if paper != 0 else f"ours - paper = {ours - paper:.3g}"
    sig = f", {abs(ours - paper) / err:.1f} sigma" if err > 0 else ""
    return f"differs: {ratio}{sig}"


# ---- the store ---------------------------------------------------------------------

def default_store() -> Path:
    """``$SEDTRANS_STORE``, else ``results/reproduce`` (the full campaign) when it holds
    sweeps, else ``results/reproduce-quick``."""
    if os.environ.get("SEDTRANS_STORE"):
        return Path(os.environ["SEDTRANS_STORE"])
    full = repo_root() / "results" / "reproduce"
    if full.is_dir() and any((d / "sweep.h5").exists() for d in full.iterdir()):
        return full
    return repo_root() / "results" / "reproduce-quick"


def load(store=None) -> dict:
    """A store as ``{name: SweepTable}`` (a path, or an already read store; default
    :func:`default_store`)."""
    if isinstance(store, dict):
        return store
    return read_store(Path(store) if store is not None else default_store())


def _concat(tables) -> SweepTable | None:
    tables = [t for t in tables if len(t)]
    if not tables:
        return None
    names = list(dict.fromkeys(c for t in tables for c in t.columns))   # union: a walk's branch is kept

    def values(t, c):
        if c in t.columns:
            return t.columns[c]
        text = any(c in u.columns and u.columns[c].dtype.kind in "US" for u in tables)
        return np.full(len(t), "" if text else np.nan)

    cols = {c: np.concatenate([values(t, c) for t in tables]) for c in names}
    cols["sweep"] = np.concatenate([np.full(len(t), t.path.name) for t in tables])
    paths = np.concatenate([np.array([str(t.path / d) for d in t["directory"]]) for t in tables])
    cols["directory"] = paths  # absolute: rows from several sweeps
    table = SweepTable(Path("/"), cols, dict(tables[0].units))
    return table


def moving(table: SweepTable) -> SweepTable:
    """The finished runs of the moving branch (``down``, or outside a walk), sorted by Θ."""
    keep = table.finished
    if "branch" in table:
        keep &= np.isin(table["branch"], ("down", ""))
    t = table.select(keep)
    order = np.argsort(t["shields"], kind="stable")
    return SweepTable(t.path, {k: v[order] for k, v in t.columns.items()}, t.units)


def by_density_ratio(store=None, branch: str = "moving") -> dict:
    """``{s: SweepTable}`` of every sweep but ``exchange``, the runs of one density ratio
    together; ``branch``: ``moving`` (:func:`moving`), ``up``, or ``all`` finished runs.
    The column ``transport`` says which runs transport (:data:`MIN_MOVING_GRAINS`)."""
    st = load(store)
    groups: dict = {}
    for name, t in st.items():
        if name == "exchange":
            continue
        for s in np.unique(t["density_ratio"]):
            groups.setdefault(float(s), []).append(t.select(t["density_ratio"] == s))
    out = {}
    for s in sorted(groups):
        t = _concat(groups[s])
        if t is None:
            continue
        t.columns["transport"] = t["n"] * t["length"] * t["width"] >= MIN_MOVING_GRAINS
        if branch == "moving":
            t = moving(t)
        elif branch == "up":
            t = t.select(t.finished & (t["branch"] == "up")) if "branch" in t else t.select(np.zeros(len(t), bool))
        else:
            t = t.select(t.finished)
        if len(t):
            out[s] = t
    return out


#: Θ_d is extrapolated from this many of the lowest-Θ runs that transport: the curve of
#: Fig. 5 is a line only near threshold (the quick trial's air flux is convex over
#: 0.01-0.3, local exponent 1.3, and a line through all of it crosses zero at 3 Θ_d).
NEAR_THRESHOLD_POINTS = 4


def threshold(table: SweepTable, density_ratio: float) -> analysis.Fit:
    """Θ_d of one density ratio: the zero of the line of Fig. 5 (``eq41``, q_sat/√Θ, for
    s ≤ :data:`BED_LOAD_MAX_S`; ``eq46``, q_sat, above) through the
    :data:`NEAR_THRESHOLD_POINTS` lowest-Θ moving runs that transport."""
    form = "eq41" if density_ratio <= BED_LOAD_MAX_S else "eq46"
    t = table.select(table["transport"])
    low = np.argsort(t["shields"], kind="stable")[:NEAR_THRESHOLD_POINTS]
    return analysis.dynamic_threshold(t["shields"][low], t["q_sat"][low], t["q_sat_err"][low], form=form)


def setup(table: SweepTable) -> str:
    """Box, averaging time and seeds of a set of runs, for the table."""
    if table is None or not len(table):
        return "no runs"
    lengths = sorted({f"{a:g} x {b:g} d" for a, b in zip(table["length"], table["width"])})
    avg = table["t_end"] - table["t_steady"]
    seeds = len(np.unique(table["seed"]))
    return (f"box {', '.join(lengths)}; averaging {np.nanmin(avg):.0f}-{np.nanmax(avg):.0f} sqrt(d/g); "
            f"{len(table)} runs, {seeds} seed(s)")


# ---- Figs. 1-2: the column alone ---------------------------------------------------

def smooth_wall(zmax: float = 2e4) -> dict:
    """Fig. 1: u⁺(z⁺) over a smooth wall with Eq. 20 (R_c = 7) and with van Driest's Eq. 21
    (R_vD = 26), in wall units (ν = u_* = 1), from the column solver.

    Returns
    -------
    dict
        ``z``, ``u_differential``, ``u_vandriest``, ``max_difference`` (largest |Δu⁺|),
        ``relative_difference`` (largest |Δu⁺|/u⁺ over z⁺ ≥ 1) and ``z0_differential``,
        ``z0_vandriest`` (z0⁺ of the log law over 300 ≤ z⁺ ≤ 3000).
    """
    grid = ColumnGrid(0.0, zmax, 0.02, 2.0, 1.02)
    prof = {m: clear_fluid_profile(column.ColumnParams(rho=1.0, nu=1.0, ustar=1.0, mixing=m), grid)
            for m in ("differential", "vandriest")}
    z = prof["differential"].z
    a, b = prof["differential"].u, prof["vandriest"].u
    m = z >= 1.0
    out = {"z": z, "u_differential": a, "u_vandriest": b, "max_difference": float(np.max(np.abs(a - b))),
           "relative_difference": float(np.max(np.abs(a - b)[m] / b[m]))}
    for k, p in prof.items():
        out[f"z0_{k}"] = analysis.log_layer_fit(p.z, p.u, 1.0, 300.0, 3000.0)["z0"]
    return out


def _bed_phi(z, phi_bed: float, width: float = 0.5):
    return phi_bed * 0.5 * (1.0 - np.tanh(z / width))


def static_bed_roughness(roughness_reynolds=None, phi_bed: float = 0.57, phi_profile=None) -> dict:
    """Fig. 2: z0 of a static bed against d u_*/ν, from the column solver.

    The bed is a volume-fraction profile φ(z) of grains at rest (mean diameter d = 1):
    ``phi_profile`` = (z, φ) from a run (its time-averaged ``profiles/phi`` with z from
    φ = φ_b/2), or a tanh step of half-width d/2 around z = 0.  The drag of Eqs. 3-4 on
    grains at rest is made self-consistent by Newton iterations (as the fix does over
    its updates); z0 is fitted over the log region (:func:`analysis.log_layer_fit`)
    from max(5 d, 50 ν/u_*) over a decade.

    Returns
    -------
    dict
        ``roughness_reynolds`` d u_*/ν, ``z0`` (in d), ``z0_plus`` (z0 u_*/ν) and the fit
        reasons (empty when fine).
    """
    re = np.geomspace(0.1, 300.0, 12) if roughness_reynolds is None else np.asarray(roughness_reynolds, float)
    z0, reasons = [], []
    for r in re:
        nu = 1.0 / r                               # u_* = d = 1
        visc = nu                                  # viscous length nu/u_*
        start = max(5.0, 50.0 * visc)
        zhi = 30.0 * start
        params = column.ColumnParams(rho=1.0, nu=nu, ustar=1.0, bed_average=1.0)
        col = Column(params, ColumnGrid(-6.0, zhi, min(0.02, visc / 4), 8.0, 1.04, zhi / 50))
        zm = col.z_mid
        phi = np.interp(zm, *phi_profile, left=phi_bed, right=0.0) if phi_profile is not None else \
            _bed_phi(zm, phi_bed)
        u = np.zeros(col.cells)
        for _ in range(40):
            beta, force = drag_linearised(params, 1.0, u)
            col.set_cells(phi, phi * beta / (math.pi / 6), phi * (beta * u - force) / (math.pi / 6))
            prof = col.solve()
            u_new = col.velocity(zm)
            if np.max(np.abs(u_new - u)) <= 1e-9 * max(np.max(np.abs(u_new)), 1e-300):
                break
            u = u_new
        fit = analysis.log_layer_fit(prof.z, prof.u, 1.0, start, 10 * start)
        z0.append(fit["z0"])
        reasons.append(fit.reason)
    z0 = np.array(z0)
    return {"roughness_reynolds": re, "z0": z0, "z0_plus": z0 * re, "reasons": reasons}


# ---- Figs. 5-13: curves against Theta and s -----------------------------------------

def flux_curves(store=None) -> dict:
    """Figs. 5-6: per density ratio, the moving runs, Θ_d (:func:`threshold`), the exponent
    of q_sat (:func:`analysis.flux_exponent` over Θ ≥ 1.5 Θ_d), and the model: for s ≤ 10
    the Eq. 40 fit over every transporting run, above it the Eq. 46 line of the threshold;
    plus the trend of Θ_d with s (:func:`analysis.power_law_fit`)."""
    out = {}
    for s, t in by_density_ratio(store).items():
        th = threshold(t, s)
        beta = 1.5 if s <= BED_LOAD_MAX_S else 1.0
        tr = t.select(t["transport"])
        exp = analysis.flux_exponent(tr["shields"], tr["q_sat"], tr["q_sat_err"], th["shields_threshold"],
                                     th.error("shields_threshold")) if th.ok else \
            analysis.Fit("", {"exponent": math.nan}, {"exponent": math.nan}, 0, reason=f"no threshold: {th.reason}")
        model = analysis.fit_bed_load_flux(tr["shields"], tr["q_sat"], tr["q_sat_err"],
                                           phi_bed=float(np.nanmean(t["phi_bed"]))) if s <= BED_LOAD_MAX_S else th
        out[s] = {"table": t, "threshold": th, "exponent": exp, "model": model, "expected_exponent": beta}
    s = np.array(list(out))
    td = np.array([v["threshold"]["shields_threshold"] for v in out.values()])
    tde = np.array([v["threshold"].error("shields_threshold") for v in out.values()])
    trend = analysis.power_law_fit(s, td, tde) if len(s) else analysis.power_law_fit([], [])
    return {"by_s": out, "trend": trend, "density_ratio": s, "threshold": td, "threshold_err": tde}


def transport_layers(store=None, curves: dict | None = None) -> dict:
    """Figs. 7-8: λ of the moving runs per density ratio, λ at Θ ≈ 2 Θ_d against s, its
    scaling at large s (:func:`analysis.transport_layer_scaling`), and ⟨w²⟩."""
    curves = curves or flux_curves(store)
    s_list, lam2, w2 = [], [], []
    for s, c in curves["by_s"].items():
        th = c["threshold"]
        if not th.ok:
            continue
        i = analysis.select_by_ratio(c["table"]["shields"], th["shields_threshold"], [math.sqrt(2.0)])
        if i:
            s_list.append(s)
            lam2.append(c["table"]["lambda"][i[0]])
            w2.append(c["table"]["w2"][i[0]])
    s_arr = np.array(s_list)
    return {"density_ratio": s_arr, "lambda": np.array(lam2), "w2": np.array(w2),
            "scaling": analysis.transport_layer_scaling(s_arr, np.array(lam2))}


def friction(store=None, curves: dict | None = None) -> dict:
    """Figs. 12-13: per density ratio, μ_d and μ_s/μ_d (:func:`analysis.friction_coefficients`
    with the Θ_d of :func:`threshold`), and the relative change of ū over the runs."""
    curves = curves or flux_curves(store)
    out = {}
    for s, c in curves["by_s"].items():
        t, th = c["table"], c["threshold"]
        td = th["shields_threshold"] if th.ok else None
        tr = t.select(t["transport"])
        f = analysis.friction_coefficients(tr["shields"], tr["n"], tr["n_err"], tr["u_bar"], tr["u_bar_err"], s,
                                           shields_threshold=td)
        u = t["u_bar"][t["transport"]]
        change = float(np.ptp(u) / np.mean(u)) if len(u) > 1 else math.nan
        out[s] = {"fit": f, "u_change": change, "threshold": td}
    return out


def run_roughness(result) -> analysis.Fit:
    """z0 of one run from its time-averaged profiles (:func:`analysis.profile_roughness`, which
    checks that the fitted range is a log region).  The profiles' stresses are in
    (ρ_p − ρ_f) g d, where ρ_f u_*² = Θ: hence ρ_f = 1/(s − 1) with u_* = √(Θ (s − 1))."""
    sc, p = result.scene, result.profiles
    s, th = float(sc["density_ratio"]), float(sc["shields"])
    return analysis.profile_roughness(p["z"], p["u"], p["tau_p"], math.sqrt(th * (s - 1.0)), 1.0 / (s - 1.0),
                                      nu=viscosity(s, float(sc["reynolds"])))


def roughness(store=None) -> dict:
    """Fig. 11: per density ratio, z0 (:func:`run_roughness`) against u_* of the moving runs
    and the focal point (:func:`analysis.focal_point`), or the reason there is none."""
    out = {}
    for s, t in by_density_ratio(store).items():
        moving_runs = t.select(t["transport"])
        fits = [run_roughness(moving_runs.result(i)) for i in range(len(moving_runs))]
        ustar = np.sqrt(moving_runs["shields"] * (s - 1.0))
        z0 = np.array([f["z0"] for f in fits])
        out[s] = {"ustar": ustar, "z0": z0, "reasons": [f.reason for f in fits],
                  "focal": analysis.focal_point(ustar, z0)}
    return out


def exchange(store=None) -> dict:
    """Fig. 14: per run of the ``exchange`` sweep, the decay n_t and the fit of Eq. 54
    (:func:`analysis.exchange_time`); and their mean T_ex."""
    st = load(store)
    if "exchange" not in st:
        return {"runs": [], "mean": math.nan, "mean_err": math.nan, "reason": "no exchange sweep in the store"}
    t = st["exchange"].select(st["exchange"].finished)
    runs = []
    for i in range(len(t)):
        r = t.result(i)
        snap = r.snapshots()
        fit = analysis.exchange_time(snap["t"], snap["vx"], float(r.attrs["area"]))
        runs.append({"shields": float(t["shields"][i]), "density_ratio": float(t["density_ratio"][i]), "fit": fit})
    good = [x["fit"] for x in runs if x["fit"].ok]
    mean, err = analysis.seed_average([f["exchange_time"] for f in good], [f.error("exchange_time") for f in good])
    reason = "" if good else "; ".join(x["fit"].reason for x in runs) or "no finished exchange run"
    return {"runs": runs, "mean": mean, "mean_err": err, "reason": reason, "table": t}


# ---- the headline table --------------------------------------------------------------

def headlines(store=None) -> list[Headline]:
    """Every headline result of issue 10 (item 5): the paper's value, ours with its error,
    the runs it comes from and the verdict of :func:`verdict`."""
    st = load(store)
    rows = []

    def add(key, figure, what, ours, err, setup_text, *, reason="", at_least=False):
        paper = PAPER[key][0]
        rows.append(Headline(key, figure, what, paper, ours, err, setup_text,
                             verdict(ours, err, paper, TOLERANCE.get(key), at_least=at_least, reason=reason),
                             PAPER[key][1], f">= {paper:g}" if at_least else ""))

    wall = smooth_wall()
    rows.append(Headline("rc_vs_van_driest", "1", "largest u+ difference over u+, Eq. 20 (R_c = 7) vs van Driest",
                         0.0, wall["relative_difference"], math.nan, "column solver, wall units",
                         "agrees (below 5%)" if wall["relative_difference"] < 0.05 else
                         f"differs: {wall['relative_difference']:.1%} > 5%", PAPER["rc_vs_van_driest"][1],
                         "quantitative"))
    bed = static_bed_roughness([0.1, 100.0])
    add("z0_smooth", "2", "z0 u_*/nu at d u_*/nu = 0.1", float(bed["z0_plus"][0]), math.nan,
        "column solver, static bed (tanh phi step)", reason=bed["reasons"][0])
    add("z0_rough", "2", "z0/d at d u_*/nu = 100", float(bed["z0"][1]), math.nan,
        "column solver, static bed (tanh phi step)", reason=bed["reasons"][1])

    curves = flux_curves(st)
    by_s = curves["by_s"]
    water, air = by_s.get(2.0), by_s.get(2000.0)

    def pick(c, name, field="exponent"):
        if c is None:
            return math.nan, math.nan, f"no runs at this density ratio", "no runs"
        f = c[name]
        return f[field], f.error(field), f.reason, setup(c["table"])

    for key, c, fig, what in (("exponent_water", water, "5a", "beta of q_sat ~ Theta^(beta-1) (Theta - Theta_d), s = 2"),
                              ("exponent_air", air, "5b", "beta of q_sat ~ Theta^(beta-1) (Theta - Theta_d), s = 2000")):
        v, e, r, su = pick(c, "exponent")
        add(key, fig, what, v, e, su, reason=r)
    for key, c, fig, what in (("threshold_water", water, "5a, 6", "Theta_d at s = 2 (zero of q_sat/sqrt(Theta))"),
                              ("threshold_air", air, "5b, 6", "Theta_d at s = 2000 (zero of q_sat)")):
        v, e, r, su = pick(c, "threshold", "shields_threshold")
        add(key, fig, what, v, e, su, reason=r)
    tr = curves["trend"]
    add("threshold_trend", "6", "exponent of Theta_d ~ s^a over the density ratios", tr["exponent"],
        tr.error("exponent"), f"{len(curves['density_ratio'])} density ratio(s)", reason=tr.reason)

    if water is not None:
        lam = water["table"]["lambda"][water["table"]["transport"]]
        su = setup(water["table"])
        rows.append(Headline("lambda_water", "7a", "lambda range in water (d)", 0.75, float(np.nanmean(lam))
                             if len(lam) else math.nan, math.nan, su,
                             (f"agrees: {np.nanmin(lam):.2g}-{np.nanmax(lam):.2g} d within 0.3-1.5 d"
                              if len(lam) and np.nanmin(lam) >= 0.3 and np.nanmax(lam) <= 1.5 else
                              f"differs: {np.nanmin(lam):.2g}-{np.nanmax(lam):.2g} d, not within 0.3-1.5 d")
                             if len(lam) else "not measured: no moving run", "Sec. III.C: from about d/2 to d",
                             "0.5-1"))
    if air is not None:
        lam = air["table"]["lambda"][air["table"]["transport"]]
        add("lambda_air", "7b", "mean lambda in air (d)", float(np.nanmean(lam)) if len(lam) else math.nan,
            float(np.nanstd(lam) / math.sqrt(len(lam))) if len(lam) > 1 else math.nan, setup(air["table"]),
            reason="no moving run")
    layers = transport_layers(st, curves)
    sc = layers["scaling"]
    add("lambda_exponent", "8", "exponent of lambda ~ s^b for s >= 100 (at Theta = 2 Theta_d)", sc["exponent"],
        sc.error("exponent"), f"{len(layers['density_ratio'])} density ratio(s)", reason=sc.reason)

    rough = roughness(st)
    for key, s, fig, want in (("focal_air", 2000.0, "10b, 11", True), ("focal_water", 2.0, "10a, 11", False)):
        if s not in rough:
            add(key, fig, "focal point", math.nan, math.nan, "no runs", reason="no runs")
            continue
        f = rough[s]["focal"]
        tested = f.ok or f.reason.startswith("no focal point")   # else too few runs with a log region
        found = (1.0 if f.ok else 0.0) if tested else math.nan
        text = f"U_f = {f['velocity']:.3g} sqrt(gd), H_f = {f['height']:.3g} d" if f.ok else f.reason
        why = "; ".join(sorted({r for r in rough[s]["reasons"] if r}))
        rows.append(Headline(key, fig, "focal point (1 = found, 0 = none)", PAPER[key][0], found, math.nan,
                             setup(by_density_ratio(st)[s]),
                             (("agrees: " if (found == 1.0) == want else "differs: ") + text) if tested else
                             f"not measured: {text}" + (f" (z0: {why})" if why else ""), PAPER[key][1],
                             "yes" if want else "none"))

    fr = friction(st, curves)
    for key, s, fig in (("mu_d_water", 2.0, "12"), ("mu_d_air", 2000.0, "12")):
        f = fr.get(s)
        add(key, fig, f"mu_d from n (Eq. 39), s = {s:g}", f["fit"]["mu_d"] if f else math.nan,
            f["fit"].error("mu_d") if f else math.nan, setup(by_s[s]["table"]) if f else "no runs",
            reason=f["fit"].reason if f else "no runs")
    if 2.0 in fr:
        uf = fr[2.0]["fit"].extra["u_fit"]
        slope, se = uf["slope"], uf.error("slope")
        rows.append(Headline("u_slope_water", "13", "d u_bar / d sqrt(Theta/Theta_d), s = 2 (sqrt(gd))", 1.0, slope, se,
                             setup(by_s[2.0]["table"]),
                             (f"agrees: slope {slope:.3g} > 2 sigma ({2 * se:.2g})" if slope > 2 * se else
                              f"differs: slope {slope:.3g} not above 2 sigma ({2 * se:.2g})")
                             if np.isfinite(slope) else f"not measured: {uf.reason}", PAPER["u_slope_water"][1],
                             "> 0"))
        add("mu_ratio", "13", "mu_s/mu_d from u_bar (Eq. 38), s = 2", fr[2.0]["fit"]["mu_ratio"],
            fr[2.0]["fit"].error("mu_ratio"), setup(by_s[2.0]["table"]), reason=fr[2.0]["fit"].reason)
    if 2000.0 in fr:
        ch = fr[2000.0]["u_change"]
        rows.append(Headline("u_change_air", "13", "relative change of u_bar over the air runs", 0.0, ch, math.nan,
                             setup(by_s[2000.0]["table"]),
                             (f"agrees: u_bar changes by {ch:.0%} (< 30%)" if ch < 0.3 else
                              f"differs: u_bar changes by {ch:.0%} (>= 30%)") if np.isfinite(ch) else
                             "not measured: fewer than 2 moving runs", PAPER["u_change_air"][1], "about 0"))

    ex = exchange(st)
    ex_setup = setup(ex.get("table")) if ex.get("table") is not None else "no runs"
    add("exchange_time", "14c", "mean T_ex over the exchange runs (sqrt(d/g))", ex["mean"], ex["mean_err"], ex_setup,
        reason=ex["reason"])
    mu = fr.get(2.0, {}).get("fit")
    t_sat = analysis.saturation_time(mu["mu_d"], mu["mu_s"], 2.0) if mu is not None and np.isfinite(mu["mu_s"]) \
        and mu["mu_s"] > 0 and mu["mu_d"] > 0 else math.nan
    ratio = ex["mean"] / t_sat if np.isfinite(t_sat) else math.nan
    add("exchange_over_saturation", "14c", "T_ex / T_sat (T_sat of Eq. 51 with our mu_d, mu_s at s = 2)", ratio,
        ratio * ex["mean_err"] / ex["mean"] if np.isfinite(ratio) else math.nan, ex_setup, at_least=True,
        reason="needs T_ex and mu_s, mu_d at s = 2")
    return rows
