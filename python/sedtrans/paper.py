"""The paper's results measured on a campaign store, each as the paper defines it (Figs. 1-14).

A *store* is a directory of sweeps (:func:`sedtrans.results.read_store`), named as in
``reproduce/quick`` and ``reproduce/full``: ``water`` (s = 2), ``air`` (s = 2000),
``density-s<S>`` (the density-ratio series) and ``exchange`` (snapshots for the
exchange time).  The functions here gather the runs of a store by density ratio,
call :mod:`sedtrans.analysis` and return numbers; :mod:`sedtrans.figures` draws them
and :mod:`sedtrans.reproduce` tabulates them against the paper's values
(:data:`PAPER`: each value as the paper states it, its kind, and the tolerance that
reading supports, with the reason) with a verdict computed from the numbers
(:func:`verdict`).

Rules used throughout (each stated where it is used):
- the *moving* branch of a walk (``down``, or runs outside a walk) carries the
  curves; the ``up`` branch (from rest) only shows hysteresis;
- a run transports when Eq. 32 counts at least one moving grain in its box;
- Θ_d is a joint fit to every transporting run (:func:`threshold`): Eq. 40 for
  s ≤ 10, the flux law q_sat = A Θ^(β−1) (Θ − Θ_d) with a free zero above;
- the flux law is read above :data:`FLUX_LAW_MIN_RATIO` Θ_d (Fig. 5, Eq. 41 as the
  large-Θ form of Eq. 40);
- a quantity "at Θ = 2 Θ_d" (Fig. 8) is the run nearest √(Θ/Θ_d) = √2.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import analysis, blocking, column
from .column import ColumnGrid, Column, clear_fluid_profile, drag_linearised
from .results import SweepTable, read_result, read_store
from .paths import archive_dir, repo_root
from .units import viscosity

__all__ = ["PAPER", "KINDS", "PaperValue", "Headline", "THRESHOLD_ENDS", "threshold_endpoints", "walk_bracket",
           "walk_bracket_text", "threshold_scale", "HOP_AVERAGE_SPEEDS", "hop_height_by_average", "MU_RATIO_RANGES", "above_zero", "mu_ratio_by_range", "verdict",
           "default_store", "load", "by_density_ratio",
           "moving", "threshold", "smooth_wall", "static_bed_roughness", "flux_curves", "transport_layers",
           "friction", "roughness", "run_roughness", "focal_crossing", "exchange", "headlines", "setup",
           "run_plateau", "run_vertical_energy", "run_exchange_decay", "exchange_by_lag", "EXCHANGE_LAG_SCAN",
           "derived", "DERIVED",
           "holds_campaign", "BED_LOAD_MAX_S", "MIN_MOVING_GRAINS",
           "FLUX_LAW_MIN_RATIO", "UBAR_RATIO_RANGE", "MIN_PROFILE_GRAINS", "FOCAL_HEIGHT_FACTOR", "SMOOTH_WALL_FIT"]

#: Density ratios up to this use the bed-load forms (Eq. 40, Fig. 5a's q_sat/√Θ): the
#: paper: the bed-load properties hold for s ≲ 10 (Sec. VI).
BED_LOAD_MAX_S = 10.0
#: A run transports when Eq. 32 counts at least this many moving grains in its box (n A):
#: a bed at rest creeps with n A of 0.02-0.05 (the quick trial: s = 200 at Θ = 0.05, s = 20
#: at 0.06, s = 2000 at 0.006), a small but positive q_sat that is not transport.
MIN_MOVING_GRAINS = 1.0
#: The flux law of Fig. 5 is read over Θ ≥ this many Θ_d: Eq. 41 is the large-Θ form of
#: Eq. 40 (and Eq. 46 the paper's asymptotic scaling in air, Sec. III.B "asymptotically").
FLUX_LAW_MIN_RATIO = 2.0
#: ū's dependence on u_* (Fig. 13) is the log-slope d ln ū / d ln u_* over this range of
#: √(Θ/Θ_d) = u_*/u_*d, the same in both media: the range the water runs cover (Θ ≤ 0.5
#: with Θ_d ≈ 0.12 reaches 2.04), so that water and air compare over one range.
UBAR_RATIO_RANGE = (1.0, 2.0)
#: A run at Θ ≈ 2 Θ_d whose box holds fewer moving grains than this (n A, Eq. 32) gives
#: λ and ⟨w²⟩ from the hops of a few grains: flagged beside the result.
MIN_PROFILE_GRAINS = 10.0
#: The crossing of the u(z) profiles is the focal point of Eq. 47 when its height is
#: within this factor of the H_f that Eq. 47 fits to z0(u_*): a factor 2 in H_f moves
#: every z0 by a factor 2, a displacement plain on Fig. 11's logarithmic axis.
FOCAL_HEIGHT_FACTOR = 2.0

#: The kinds of the paper's values.
KINDS = {"stated": "stated number", "rounded": "rounded classical value", "figure": "reading of a figure",
         "model": "the paper's model evaluated"}


@dataclass(frozen=True)
class PaperValue:
    """One of the paper's values: as the paper states it, where, its kind, the tolerance
    that reading supports and why.

    ``value`` None: computed from the paper's model for each store (kind ``model``; the
    headline says with which numbers).  The verdict band is ``band`` (absolute) when given,
    else ``tolerance`` × |value|, and never narrower than 2 σ of our value."""

    value: float | None
    where: str
    kind: str
    reason: str
    tolerance: float | None = None
    band: float | None = None
    text: str = ""          # the claim in words when not a number ("none", "> 0", ...)

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"kind = {self.kind!r}: must be one of {sorted(KINDS)}")


#: The paper's headline values (Durán, Andreotti & Claudin 2012).
PAPER = {
    "rc_vs_van_driest": PaperValue(
        0.0, "Fig. 1: Eq. 20 with R_c = 7 against van Driest's Eq. 21 (R_vD = 26), 'quantitative agreement'",
        "figure", "the two curves of Fig. 1 coincide on its linear u+ axis: a difference of 5% of u+ would show",
        band=0.05, text="quantitative"),
    "z0_smooth_closure": PaperValue(
        None, "Fig. 2, Sec. II.D.1: at small d u_*/nu a static bed is a smooth wall, z0 u_*/nu the smooth-wall value "
        "of the model's own closure (Eq. 20, R_c = 7, kappa = 0.4; van Driest with R_vD = 26 in the note)",
        "model", "fitted over the same range of z u_*/nu as ours; the band is how much the closure's own value moves "
        "between that range and 300-3000 (a log fit's systematic)"),
    "z0_smooth": PaperValue(
        0.1, "Sec. II.D.1: 'z0 = 0.1 nu/u_*' over a smooth wall (the classical value)", "rounded",
        "kept from before: one significant figure alone would allow 50%; the sharp test is the closure's own value "
        "(the row above)", tolerance=0.3),
    "z0_rough": PaperValue(
        0.2, "Sec. II.D.2: z0 'converges to about d/5' for large d u_*/nu (Fig. 2)", "figure",
        "read off Fig. 2's logarithmic axis at its largest d u_*/nu; kept from before", tolerance=0.5),
    "flux_linearity_water": PaperValue(
        0.0, "Fig. 5a, Eq. 41: q_sat/sqrt(Theta) linear in Theta (the large-Theta form of Eq. 40); measured as the "
        "relative change of its slope over Theta >= 2 Theta_d", "figure",
        "the paper reads its own Eq. 40 curve (the full line of Fig. 5a) as linear: the band is how much Eq. 40 "
        "with the paper's values (Theta_d = 0.12, mu_s = 6 mu_d) bends q/sqrt(Theta) over the same Theta", text="linear"),
    "local_exponent_water": PaperValue(
        None, "Fig. 5a, Eq. 40: the local exponent beta of q_sat ~ Theta^(beta-1) (Theta - Theta_d) over Theta >= "
        "2 Theta_d, against Eq. 40 at our Theta_d and mu_s/mu_d (from u_bar, Fig. 13) on the same Theta",
        "model", "a computed value compared like with like: 2 sigma of the difference (ours and the model's "
        "propagated errors), no further tolerance"),
    "flux_linearity_air": PaperValue(
        0.0, "Fig. 5b, Eq. 46: q_sat linear in Theta ('scales asymptotically as Theta'); the relative change of its "
        "slope over Theta >= 2 Theta_d", "model",
        "Eq. 46 is a line and the paper draws it through its air points: no bend beyond 2 sigma", text="linear"),
    "threshold_water": PaperValue(
        0.12, "Sec. III.B: Theta_d = 0.12 at s = 2 (the zero of the flux); ours the Eq. 40 fit to every moving run",
        "stated", "the paper states no error; 30%, kept from before", tolerance=0.3),
    "threshold_air": PaperValue(
        0.004, "Sec. III.B: Theta_d = 0.004 at s = 2000; ours the flux law with a free zero fitted to every moving run",
        "stated", "the paper states no error; 50%, kept from before", tolerance=0.5),
    "threshold_trend": PaperValue(
        -0.49, "Fig. 6: Theta_d 'decreases rapidly with the density ratio'; the paper quotes Theta_d at s = 2 and 2000 "
        "only (Sec. III.B), and -0.49 is the exponent through those two, ln(0.004/0.12)/ln(1000); ours the same "
        "two-point exponent through our Theta_d at s = 2 and 2000 (a power law fitted to every density ratio in the "
        "note: Fig. 6's points are not quoted, so its shape is not a paper value)",
        "stated", "derived from two stated numbers over three decades of s; 30%, kept from before", tolerance=0.3),
    "lambda_water": PaperValue(
        0.75, "Sec. III.C: lambda 'from about d/2 to d' in water", "stated",
        "'about' d/2 and d: every run within 0.3-1.5 d, kept from before", text="0.5-1"),
    "lambda_air": PaperValue(
        50.0, "Sec. III.C: lambda about 50 d in air, roughly independent of u_*", "stated",
        "'about 50 d', 'roughly': 50%, kept from before", tolerance=0.5),
    "lambda_exponent": PaperValue(
        1.0, "Fig. 8: lambda proportional to (rho_p/rho_f) d at large s", "figure",
        "a slope read off a log-log figure over s = 100-2000: 0.2, kept from before", tolerance=0.2),
    "hop_height": PaperValue(
        1.0, "Fig. 8, Sec. III.C: lambda 'effectively determined by the average hop height <w^2>/g' for s >~ 10; "
        "ours lambda g/<w^2> (geometric mean over s >= 10), <w^2> over the grains moving faster than sqrt(gd)/2 "
        "(the paper's criterion of Sec. V.B)", "figure",
        "lambda/d and <w^2>/gd are drawn on one logarithmic axis spanning three decades: equal within 50%",
        tolerance=0.5),
    "focal_air": PaperValue(
        1.0, "Figs. 10b-11, Eq. 47: a focal point in air, where the u(z) profiles cross", "figure",
        "the crossing above the height of maximum transport, its height within a factor "
        f"{FOCAL_HEIGHT_FACTOR:g} of Eq. 47's H_f", text="yes"),
    "focal_water": PaperValue(
        0.0, "Figs. 10a-11: no focal point in bed load ('Eq. (47) does not reproduce the data' below s ~ 10)",
        "figure", "as for air: no crossing, or one that Eq. 47 does not place", text="none"),
    "mu_d_water": PaperValue(1.0, "Fig. 12, Eq. 39: mu_d = 1 ('has the same value ~ 1')", "stated",
                             "'~ 1': 50%, kept from before", tolerance=0.5),
    "mu_d_air": PaperValue(1.0, "Fig. 12: mu_d = 1 in saltation too", "stated", "'~ 1': 50%, kept from before",
                           tolerance=0.5),
    "ubar_log_slope_water": PaperValue(
        None, "Fig. 13, Eq. 38: u_bar linear in sqrt(Theta/Theta_d); the log-slope d ln u_bar / d ln u_* over "
        f"{UBAR_RATIO_RANGE[0]:g} < sqrt(Theta/Theta_d) <= {UBAR_RATIO_RANGE[1]:g}, against Eq. 38 with the paper's "
        "mu_s = 6 mu_d on the same sqrt(Theta/Theta_d)", "model",
        "Fig. 13 tells Eq. 38 from Eq. 45 (a log-slope of 0) and no finer: the band is half Eq. 38's log-slope"),
    "ubar_log_slope_air": PaperValue(
        0.0, "Fig. 13, Eq. 45: u_bar 'roughly constant' in air; the log-slope d ln u_bar / d ln u_* over "
        f"{UBAR_RATIO_RANGE[0]:g} < sqrt(Theta/Theta_d) <= {UBAR_RATIO_RANGE[1]:g}", "figure",
        "'roughly constant' tells Eq. 45 from Eq. 38 and no finer: the band is half Eq. 38's log-slope (paper's "
        "mu_s = 6 mu_d) on the same sqrt(Theta/Theta_d)", text="about 0"),
    "mu_ratio": PaperValue(6.0, "Sec. IV.C.2: mu_s '~ 6 times larger than' mu_d", "stated",
                           "'~ 6': 50%, kept from before", tolerance=0.5),
    "exchange_time": PaperValue(70.0, "Fig. 14c: T_ex = 70 sqrt(d/g) ('a mean value')", "stated",
                                "the paper states no error; 50%, kept from before", tolerance=0.5),
    "exchange_over_saturation": PaperValue(
        10.0, "Sec. V.B: T_ex 'larger at least by one order of magnitude' than T_sat (Eq. 51)", "stated",
        "'at least': ours >= 10 - 2 sigma", text=">= 10"),
}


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
    note: str = ""          # where the paper's value comes from
    paper_text: str = ""    # the paper's claim when it is not a number ("> 0", "none", ...)
    kind: str = ""          # KINDS value
    tolerance: str = ""     # the band used and its reason
    caveat: str = ""        # what the reader must know about ours (few grains, no plateau, ...)


def verdict(ours: float, error: float, paper: float, tolerance: float | None = None, *, at_least: bool = False,
            reason: str = "", band: float | None = None) -> str:
    """A one-line verdict from the numbers alone.

    ``agrees`` when |ours − paper| ≤ max(2 σ, ``band``) (``band`` defaults to
    ``tolerance`` × |paper|; or, with ``at_least``, ours ≥ paper − 2σ); otherwise
    ``differs`` with the ratio (or the difference, for a paper value of 0) and the
    distance in σ; ``not measured`` with the reason when ours is NaN.
    """
    if not np.isfinite(ours):
        return f"not measured: {reason or 'no value'}"
    err = error if np.isfinite(error) else 0.0
    if at_least:
        ok = ours >= paper - 2 * err
        return (f"agrees: {ours:.3g} >= {paper:.3g}" if ok else
                f"differs: {ours:.3g} < {paper:.3g}" + (f" by {(paper - ours) / err:.1f} sigma" if err > 0 else ""))
    allowed = band if band is not None else (tolerance or 0.0) * abs(paper)
    within = max(2 * err, allowed)
    if abs(ours - paper) <= within:
        how = "2 sigma" if within == 2 * err else (f"{tolerance:.0%}" if band is None else f"band {allowed:.2g}")
        return f"agrees (within {within:.2g}: {how})"
    ratio = f"ours/paper = {ours / paper:.2f}" if paper != 0 else f"ours - paper = {ours - paper:.3g}"
    sig = f", {abs(ours - paper) / err:.1f} sigma" if err > 0 else ""
    return f"differs: {ratio}{sig}"


# ---- the store ---------------------------------------------------------------------

def default_store() -> Path:
    """``$SEDTRANS_STORE``, else the first that holds every sweep of its campaign (the sweep
    files of ``reproduce/full`` or ``reproduce/quick``): the committed archive of the full
    campaign (``reproduce/store/full``, :mod:`sedtrans.archive`), its store
    ``results/reproduce``, the archive of the quick campaign (``reproduce/store/quick``); else
    ``results/reproduce-quick``.  A campaign under way (some of its sweeps archived) is not
    the default: its report would lack the rest."""
    if os.environ.get("SEDTRANS_STORE"):
        return Path(os.environ["SEDTRANS_STORE"])
    for store, campaign in ((archive_dir("full"), "full"), (repo_root() / "results" / "reproduce", "full"),
                            (archive_dir("quick"), "quick")):
        if holds_campaign(store, campaign):
            return store
    return repo_root() / "results" / "reproduce-quick"


def holds_campaign(store, campaign: str) -> bool:
    """Whether ``store`` holds a sweep table (``sweep.h5``) for every sweep file of
    ``reproduce/<campaign>`` (and at least one)."""
    store = Path(store)
    held = {d.name for d in store.iterdir() if (d / "sweep.h5").exists()} if store.is_dir() else set()
    wanted = {f.stem for f in (repo_root() / "reproduce" / campaign).glob("*.toml")}
    return bool(held) and wanted <= held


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


def walk_bracket(table: SweepTable) -> tuple[float, float]:
    """Where the moving branch stops, which no fit enters: the highest Θ that does not
    transport below the lowest that does (:data:`MIN_MOVING_GRAINS`), and that lowest; NaN
    for a side without a run.  A run below one moving grain counts as stopped although its
    flux need not be zero, so the flux's zero can lie below the bracket (s = 1000 of the full
    store: 0.99 grains and q_sat = 5e-4 at 0.0084).  ``table`` as :func:`by_density_ratio` gives it (the moving
    branch of every bed: a bed that stops above another's lowest moving run does not count)."""
    moves = np.asarray(table["transport"], bool)
    th = np.asarray(table["shields"], float)
    if not moves.any():
        return (float(np.nanmax(th)) if len(th) else math.nan), math.nan
    low = float(th[moves].min())
    below = th[~moves & (th < low)]
    return (float(below.max()) if len(below) else math.nan), low


def walk_bracket_text(table: SweepTable) -> str:
    """:func:`walk_bracket` as the threshold rows' note says it."""
    stopped, low = walk_bracket(table)
    if not np.isfinite(low):
        return "no run of the moving branch transports"

    def grains(theta):
        return _moving_count(table, int(np.flatnonzero(np.asarray(table["shields"]) == theta)[0]))

    # below one moving grain a run counts as stopped, though its flux need not be zero: the zero can lie below it
    return (f"the moving branch transports down to Theta = {low:.3g} ({grains(low):.3g} moving grains in the box)"
            + (f" and stops at {stopped:.3g} ({grains(stopped):.2g})" if np.isfinite(stopped) else ", its lowest run"))


def threshold_scale(table: SweepTable, fit: analysis.Fit) -> tuple[float, str]:
    """The Θ_d that places a run at a multiple of the threshold (λ and ⟨w²⟩ at 2 Θ_d, ū over a
    range of √(Θ/Θ_d)), and what it is: the fitted Θ_d (:func:`threshold`) when it is a
    measurement; else the middle of where the moving branch stops (:func:`walk_bracket`), which
    holds the flux's zero to within the grid and the one-grain criterion, said in the note;
    else NaN.  It is never the value of a Θ_d row."""
    if fit.ok:
        return float(fit["shields_threshold"]), ""
    stopped, low = walk_bracket(table)
    if not (np.isfinite(stopped) and np.isfinite(low)):
        return math.nan, ""
    mid = 0.5 * (stopped + low)
    return mid, (f"Theta_d not measured by the fit: runs placed with Theta_d = {mid:.3g}, the middle of where the "
                 f"moving branch stops ({stopped:.3g}-{low:.3g})")


def threshold(table: SweepTable, density_ratio: float) -> analysis.Fit:
    """Θ_d of one density ratio from a joint fit to every moving run that transports, which
    does not depend on which runs are the lowest: Eq. 40 for s ≤ :data:`BED_LOAD_MAX_S`
    (:func:`analysis.fit_bed_load_flux`, Θ_d, μ_d and μ_s together), the flux law
    q_sat = A Θ^(β−1) (Θ − Θ_d) with a free zero and exponent above
    (:func:`analysis.fit_flux_law`).  The paper defines Θ_d as the zero of the flux
    (Sec. III.B)."""
    t = table.select(table["transport"])
    if density_ratio <= BED_LOAD_MAX_S:
        phi = float(np.nanmean(t["phi_bed"])) if len(t) else 0.57
        fit = analysis.fit_bed_load_flux(t["shields"], t["q_sat"], t["q_sat_err"], phi_bed=phi)
    else:
        fit = analysis.fit_flux_law(t["shields"], t["q_sat"], t["q_sat_err"])
    v, e = fit.values.get("shields_threshold", math.nan), fit.errors.get("shields_threshold", math.nan)
    if fit.ok and not above_zero(v, e):
        # a zero at its bound (or within its error of it) is the law's other parameters taking its place
        return dataclasses.replace(fit, reason=f"the fitted zero {v:.2g} +- {e:.2g} is within 2 sigma of 0: the "
                                               "runs do not fix it (the law's zero and exponent trade off)")
    return fit


# ---- what the report reads of a run beyond its summary and profiles -----------------
# Each is read from a compact copy's /derived group (sedtrans.results.write_compact) or
# computed from the run's time series or snapshots; derived() computes the group with
# these same functions, so that a report made from an archive is the report of its store.

#: The datasets of a compact copy's ``/derived`` group and their units (:func:`derived`).
DERIVED = {"q_sat_plateau": "1", "w2_moving": "g d", "w2_moving_err": "g d", "moving_per_snapshot": "grains",
           "exchange_lag": "sqrt(d/g)", "exchange_n_t": "1/d^2", "exchange_n_t_err": "1/d^2",
           "exchange_ensemble": "grains", "exchange_record": "sqrt(d/g)"}


def _derived(result, *names):
    missing = [n for n in names if n not in result.derived]
    if missing:
        raise ValueError(f"{result.path}: a compact copy without /derived/{missing[0]}: archive it again from its "
                         "store (python -m sedtrans.reproduce archive)")
    return [result.derived[n] for n in names]


def run_plateau(result) -> bool:
    """Whether the q_sat error of a run reached its plateau (:mod:`sedtrans.blocking`): its
    attribute, or for an older result the window of its time series (or its ``/derived``)."""
    if "q_sat_plateau" in result.attrs:
        return bool(result.attrs["q_sat_plateau"])
    if result.compact:
        return bool(_derived(result, "q_sat_plateau")[0])
    ts = result.timeseries
    return blocking.window(ts["t"], ts["q"], float(result.summary["t_steady"]), float(result.summary["t_end"])).plateau


def run_vertical_energy(result) -> tuple[float, float, float]:
    """⟨w²⟩ of Fig. 8 over the moving grains of one run, its error and the mean number of
    moving grains per snapshot: :func:`analysis.moving_vertical_energy` on its snapshots
    (u > √(gd)/2, Sec. V.B), NaN without snapshots."""
    if result.compact:
        return tuple(float(v) for v in _derived(result, "w2_moving", "w2_moving_err", "moving_per_snapshot"))
    snap = result.snapshots()
    if not len(snap["t"]):
        return math.nan, math.nan, 0.0
    return analysis.moving_vertical_energy(snap["t"], snap["vx"], snap["vz"])


def run_exchange_decay(result) -> dict:
    """The decay n_t of Eq. 53 of one run, averaged over every snapshot as the time origin
    (:func:`analysis.exchange_decay_averaged`): ``lag``, ``n_t``, ``n_t_err``, ``ensemble``
    and the ``record`` it was measured on, the arguments of :func:`analysis.exchange_decay_fit`."""
    keys = ("lag", "n_t", "n_t_err", "ensemble", "record")
    if result.compact:
        out = dict(zip(keys, _derived(result, *(f"exchange_{k}" for k in keys))))
        return {**out, "record": float(out["record"])}
    snap = result.snapshots()
    lag, n_t, err, ensemble = analysis.exchange_decay_averaged(snap["t"], snap["vx"], float(result.attrs["area"]))
    record = float(np.ptp(np.asarray(snap["t"], float))) if len(snap["t"]) else 0.0
    return dict(zip(keys, (lag, n_t, err, ensemble, record)))


def derived(result) -> dict:
    """The ``/derived`` group of a run's compact copy (:func:`sedtrans.results.write_compact`):
    name -> (value, units) (:data:`DERIVED`) of everything the report computes from its time
    series and snapshots, by :func:`run_plateau`, :func:`run_vertical_energy` and
    :func:`run_exchange_decay`."""
    values = dict(zip(("w2_moving", "w2_moving_err", "moving_per_snapshot"), run_vertical_energy(result)))
    values.update({f"exchange_{k}": v for k, v in run_exchange_decay(result).items()})
    values["q_sat_plateau"] = run_plateau(result)
    return {name: (values[name], unit) for name, unit in DERIVED.items()}


@functools.lru_cache(maxsize=4096)
def _plateau(path: str, mtime_ns: int) -> bool:
    """:func:`run_plateau` of a result file, cached by path and modification time (an
    archive rewrites its files in place)."""
    return run_plateau(read_result(path))


def setup(table: SweepTable) -> str:
    """Box, averaging time, seeds and the error plateaus of a set of runs, for the table."""
    if table is None or not len(table):
        return "no runs"
    lengths = sorted({f"{a:g} x {b:g} d" for a, b in zip(table["length"], table["width"])})
    avg = table["t_end"] - table["t_steady"]
    seeds = len(np.unique(table["seed"]))
    paths = [p for p in table.result_paths if p is not None]
    plateaus = sum(_plateau(str(Path(p).resolve()), Path(p).stat().st_mtime_ns) for p in paths)
    return (f"box {', '.join(lengths)}; averaging {np.nanmin(avg):.0f}-{np.nanmax(avg):.0f} sqrt(d/g); "
            f"{len(table)} runs, {seeds} seed(s); q_sat error plateau in {plateaus} of {len(paths)}")


# ---- Figs. 1-2: the column alone ---------------------------------------------------

#: z0⁺ of a smooth wall is fitted over this range of z⁺ unless told (Fig. 1: the log law
#: from z⁺ ≈ 30-50 on, Pope, Turbulent Flows, Sec. 7.1.4; one decade).
SMOOTH_WALL_FIT = (300.0, 3000.0)


def smooth_wall(zmax: float = 2e4, fit_range: tuple = SMOOTH_WALL_FIT) -> dict:
    """Fig. 1: u⁺(z⁺) over a smooth wall with Eq. 20 (R_c = 7) and with van Driest's Eq. 21
    (R_vD = 26), in wall units (ν = u_* = 1), from the column solver.

    Returns
    -------
    dict
        ``z``, ``u_differential``, ``u_vandriest``, ``max_difference`` (largest |Δu⁺|),
        ``relative_difference`` (largest |Δu⁺|/u⁺ over z⁺ ≥ 1) and ``z0_differential``,
        ``z0_vandriest`` (z0⁺ of the log law over ``fit_range`` of z⁺).
    """
    grid = ColumnGrid(0.0, zmax, 0.02, 2.0, 1.02)
    prof = {m: clear_fluid_profile(column.ColumnParams(rho=1.0, nu=1.0, ustar=1.0, mixing=m), grid)
            for m in ("differential", "vandriest")}
    z = prof["differential"].z
    a, b = prof["differential"].u, prof["vandriest"].u
    m = z >= 1.0
    out = {"z": z, "u_differential": a, "u_vandriest": b, "max_difference": float(np.max(np.abs(a - b))),
           "relative_difference": float(np.max(np.abs(a - b)[m] / b[m])), "fit_range": tuple(fit_range)}
    for k, p in prof.items():
        out[f"z0_{k}"] = analysis.log_layer_fit(p.z, p.u, 1.0, *fit_range)["z0"]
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
        ``roughness_reynolds`` d u_*/ν, ``z0`` (in d), ``z0_plus`` (z0 u_*/ν), the fit
        reasons (empty when fine) and ``fit_plus``, each fit's range of z u_*/ν.
    """
    re = np.geomspace(0.1, 300.0, 12) if roughness_reynolds is None else np.asarray(roughness_reynolds, float)
    z0, reasons, ranges = [], [], []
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
        ranges.append((start * r, 10 * start * r))  # z u_*/nu with u_* = 1, nu = 1/r
    z0 = np.array(z0)
    return {"roughness_reynolds": re, "z0": z0, "z0_plus": z0 * re, "reasons": reasons, "fit_plus": ranges}


# ---- Figs. 5-13: curves against Theta and s -----------------------------------------

def _model_exponent(shields, shields_threshold: float, velocity_ratio: float):
    """β of Eq. 40 read as the data are (:func:`analysis.flux_exponent` over Θ ≥
    FLUX_LAW_MIN_RATIO Θ_d), with Θ_d and r = √(μ_d/μ_s) given (the amplitude drops out)."""
    q = analysis.bed_load_flux(shields, shields_threshold, 1.0, 1.0 / velocity_ratio**2, 1.0)
    return analysis.flux_exponent(shields, q, None, shields_threshold, min_ratio=FLUX_LAW_MIN_RATIO)["exponent"]


#: The density ratios the paper quotes Θ_d at (Sec. III.B): the ends of the Θ_d ∝ s^a row.
THRESHOLD_ENDS = (2.0, 2000.0)


def above_zero(value, error) -> np.ndarray:
    """Where a threshold is distinct from zero, more than 2 sigma above it: its logarithm (Fig.
    6's axes, the Θ_d ∝ s^a rows) is then defined within its error."""
    value, error = np.asarray(value, float), np.asarray(error, float)
    return np.isfinite(value) & (value > 0) & ~(2 * error >= value)


def threshold_endpoints(curves: dict) -> dict:
    """The exponent a of Θ_d ∝ s^a through our Θ_d at the two density ratios the paper
    quotes (:data:`THRESHOLD_ENDS`), as the paper's −0.49 is made from its two values.

    Returns
    -------
    dict
        ``exponent`` a = ln(Θ_d(s₂)/Θ_d(s₁)) / ln(s₂/s₁) and its ``error``
        √((σ₁/Θ₁)² + (σ₂/Θ₂)²) / ln(s₂/s₁) (NaN with a ``reason`` when either end is
        unmeasured); ``note``: the power law fitted to every measured density ratio and the
        two-point exponent between neighbouring ones, which say whether Θ_d(s) is a power law.
    """
    s, td, te = curves["density_ratio"], curves["threshold"], curves["threshold_err"]
    ok = above_zero(td, te)
    at = {float(x): (float(v), float(e)) for x, v, e, k in zip(s, td, te, ok) if k}
    zero = [f"{float(x):g} ({float(v):.2g} +- {float(e):.2g})" for x, v, e, k in zip(s, td, te, ok)
            if np.isfinite(v) and not k]
    lo, hi = THRESHOLD_ENDS
    steps = sorted(at)
    parts = []
    tr = curves["trend"]
    if tr.ok:
        parts.append(f"a power law through every density ratio with Theta_d above 2 sigma: a = {tr['exponent']:.3g} +- "
                     f"{tr.error('exponent'):.2g}" + (f" (chi2_red = {tr.chi2_red:.2g})" if np.isfinite(tr.chi2_red)
                                                       else ""))
    if len(steps) > 1:
        parts.append("between neighbouring s: " + ", ".join(
            f"{a:g}-{b:g}: {math.log(at[b][0] / at[a][0]) / math.log(b / a):.2f}" for a, b in zip(steps, steps[1:])))
    if zero:
        parts.append(f"Theta_d within 2 sigma of zero at s = {', '.join(zero)}")
    brackets = [(x, walk_bracket(v["table"])) for x, v in curves.get("by_s", {}).items()]
    brackets = [f"s = {x:g}: {a:.3g}-{b:.3g}" for x, (a, b) in brackets if np.isfinite(a) and np.isfinite(b)]
    if brackets:
        parts.append(f"where the moving branches stop (no fit; Theta stopped-moving): {', '.join(brackets)}")
    note = "; ".join(parts)
    if lo not in at or hi not in at:
        missing = " and ".join(f"{x:g}" for x in (lo, hi) if x not in at)
        return {"exponent": math.nan, "error": math.nan, "note": note,
                "reason": f"needs Theta_d at s = {lo:g} and {hi:g}, each above 2 sigma: not at s = {missing}"}
    (t1, e1), (t2, e2) = at[lo], at[hi]
    span = math.log(hi / lo)
    err = math.hypot(e1 / t1, e2 / t2) / span if np.isfinite(e1) and np.isfinite(e2) else math.nan
    return {"exponent": math.log(t2 / t1) / span, "error": err, "note": note, "reason": ""}


def flux_curves(store=None) -> dict:
    """Figs. 5-6: per density ratio, the moving runs, Θ_d (:func:`threshold`), the flux law
    read as the paper reads it over Θ ≥ :data:`FLUX_LAW_MIN_RATIO` Θ_d: the linearity of
    q_sat/√Θ (s ≤ 10, Eq. 41) or of q_sat (above, Eq. 46) (:func:`analysis.flux_linearity`)
    and the local exponent β of q_sat ∝ Θ^(β−1)(Θ − Θ_d) (:func:`analysis.flux_exponent`);
    the model curve (the Θ_d fit); and the trend of Θ_d with s (:func:`analysis.power_law_fit`
    over the thresholds more than 2 sigma above zero)."""
    out = {}
    for s, t in by_density_ratio(store).items():
        th = threshold(t, s)
        tr = t.select(t["transport"])
        td, tde = th["shields_threshold"], th.error("shields_threshold")
        bed_load = s <= BED_LOAD_MAX_S
        start, start_note = FLUX_LAW_MIN_RATIO * td, ""
        if not th.ok:
            # Θ ≥ 2 Θ_d holds on every run above twice the lowest moving one, whatever Θ_d is
            low = walk_bracket(t)[1]
            start = FLUX_LAW_MIN_RATIO * low
            start_note = (f"Theta_d not measured: over Theta >= {FLUX_LAW_MIN_RATIO:g} x {low:.3g}, the lowest moving "
                          "run (an upper bound of Theta_d)")
        if np.isfinite(start):
            lin = analysis.flux_linearity(tr["shields"], tr["q_sat"], tr["q_sat_err"], 1.5 if bed_load else 1.0,
                                          start)
        else:
            lin = analysis.failed_fit("", ("slope_change", "zero", "amplitude"), 0, f"no threshold: {th.reason}")
        if th.ok:
            exp = analysis.flux_exponent(tr["shields"], tr["q_sat"], tr["q_sat_err"], td, tde,
                                         min_ratio=FLUX_LAW_MIN_RATIO)
        else:
            exp = analysis.failed_fit("", ("exponent",), 0, f"no threshold: {th.reason}")
        scale, scale_note = threshold_scale(t, th)
        out[s] = {"table": t, "threshold": th, "linearity": lin, "exponent": exp, "model": th,
                  "range_from": start, "range_note": start_note, "scale": scale, "scale_note": scale_note}
    s = np.array(list(out))
    td = np.array([v["threshold"]["shields_threshold"] for v in out.values()])
    tde = np.array([v["threshold"].error("shields_threshold") for v in out.values()])
    up = above_zero(td, tde)
    trend = analysis.power_law_fit(s[up], td[up], tde[up]) if len(s) else analysis.power_law_fit([], [])
    return {"by_s": out, "trend": trend, "density_ratio": s, "threshold": td, "threshold_err": tde}


def _moving_count(table: SweepTable, i: int) -> float:
    """n A of run i: the moving grains in its box (Eq. 32)."""
    return float(table["n"][i] * table["length"][i] * table["width"][i])


def _run_at_twice_threshold(c: dict) -> list[int]:
    """[the index of the run nearest Θ = 2 Θ_d] of a density ratio of :func:`flux_curves`,
    placed by :func:`threshold_scale`; [] without a scale or a run."""
    if not np.isfinite(c["scale"]):
        return []
    return analysis.select_by_ratio(c["table"]["shields"], c["scale"], [math.sqrt(2.0)])


def transport_layers(store=None, curves: dict | None = None) -> dict:
    """Figs. 7-8: λ at Θ ≈ 2 Θ_d against s, its scaling at large s
    (:func:`analysis.transport_layer_scaling`), and ⟨w²⟩ over the moving grains of the same
    run (:func:`run_vertical_energy`: u > √(gd)/2, Sec. V.B),
    with the number of moving grains n A of each run (:data:`MIN_PROFILE_GRAINS`); the run is
    placed by :func:`threshold_scale`, and ``scale_notes`` lists (s, note) where that is not
    the fitted Θ_d."""
    curves = curves or flux_curves(store)
    rows, notes = [], []
    for s, c in curves["by_s"].items():
        t, i = c["table"], _run_at_twice_threshold(c)
        if not i:
            continue
        w2, w2e, _ = run_vertical_energy(t.result(i[0]))
        rows.append((s, t["lambda"][i[0]], w2, w2e, _moving_count(t, i[0])))
        if c["scale_note"]:
            notes.append((s, f"s = {s:g}: {c['scale_note']} (the run at Theta = {t['shields'][i[0]]:.3g})"))
    s_arr, lam, w2, w2e, grains = (np.array(v, float) for v in zip(*rows)) if rows else [np.empty(0)] * 5
    return {"density_ratio": s_arr, "lambda": lam, "w2": w2, "w2_err": w2e, "moving_grains": grains,
            "scaling": analysis.transport_layer_scaling(s_arr, lam), "scale_notes": notes}


def _log_slope_range(x):
    x = np.asarray(x, float)
    return (x > UBAR_RATIO_RANGE[0]) & (x <= UBAR_RATIO_RANGE[1] + 1e-9)


def _eq38_log_slope(x) -> float:
    """d ln ū / d ln u_* of Eq. 38 with the paper's μ_s = 6 μ_d, read as the data are (a
    log-log line over the same √(Θ/Θ_d))."""
    x = np.asarray(x, float)
    return analysis.power_law_fit(x, x - math.sqrt(1.0 / 6.0))["exponent"]


def friction(store=None, curves: dict | None = None) -> dict:
    """Figs. 12-13: per density ratio, μ_d and μ_s/μ_d (:func:`analysis.friction_coefficients`
    with the Θ_d of :func:`threshold`), and ū's log-slope d ln ū / d ln u_* over
    :data:`UBAR_RATIO_RANGE` of √(Θ/Θ_d) (:func:`analysis.power_law_fit`) with Eq. 38's
    (paper's μ_s = 6 μ_d) on the same points."""
    curves = curves or flux_curves(store)
    out = {}
    for s, c in curves["by_s"].items():
        t, th = c["table"], c["threshold"]
        td = th["shields_threshold"] if th.ok else None
        tr = t.select(t["transport"])
        f = analysis.friction_coefficients(tr["shields"], tr["n"], tr["n_err"], tr["u_bar"], tr["u_bar_err"], s,
                                           shields_threshold=td)
        if np.isfinite(c["scale"]) and c["scale"] > 0:
            x = analysis.shear_velocity_ratio(tr["shields"], c["scale"])
            r = _log_slope_range(x)
            slope = analysis.power_law_fit(x[r], tr["u_bar"][r], tr["u_bar_err"][r])
            model = _eq38_log_slope(x[r]) if r.sum() >= 2 else math.nan
        else:
            slope = analysis.failed_fit("", ("exponent", "prefactor"), 0, "no threshold")
            model = math.nan
        out[s] = {"fit": f, "log_slope": slope, "eq38_log_slope": model, "threshold": td,
                  "scale_note": c["scale_note"]}
    return out


def run_roughness(result) -> analysis.Fit:
    """z0 of one run from its time-averaged profiles (:func:`analysis.profile_roughness`, which
    checks that the fitted range is a log region).  The profiles' stresses are in
    (ρ_p − ρ_f) g d, where ρ_f u_*² = Θ: hence ρ_f = 1/(s − 1) with u_* = √(Θ (s − 1))."""
    sc, p = result.scene, result.profiles
    s, th = float(sc["density_ratio"]), float(sc["shields"])
    return analysis.profile_roughness(p["z"], p["u"], p["tau_p"], math.sqrt(th * (s - 1.0)), 1.0 / (s - 1.0),
                                      nu=viscosity(s, float(sc["reynolds"])))


def focal_crossing(results, ustar) -> analysis.Fit:
    """Where the time-averaged u(z) of runs at several u_* cross (Fig. 10):
    :func:`analysis.profile_crossing` on their common heights, from above the highest
    maximum of the flux density ϑ (the point of maximum transport of Fig. 10's insets,
    "at about 1 d" in bed load: the dense layer and the bed, where every profile goes to
    zero together, are not a focal point) up to the lowest column top."""
    if len(results) < 3:
        return analysis.failed_fit("u(H_f) = U_f for every u_* (Eq. 47)", ("height", "velocity"), len(results),
                                   f"{len(results)} moving run(s): a crossing needs 3 profiles")
    tops = [float(r.profiles["z"][-1]) for r in results]
    zmax_transport = max(analysis.velocity_at_max_transport(r.grain_profiles["z"], r.grain_profiles["flux_density"],
                                                           r.profiles["z"], r.profiles["u"])[0] for r in results)
    zmin = max(zmax_transport, 0.1) if np.isfinite(zmax_transport) else 0.5
    z = np.geomspace(zmin, min(tops), 400)
    U = np.array([np.interp(z, r.profiles["z"], r.profiles["u"]) for r in results])
    return analysis.profile_crossing(z, U, ustar, zmin)


def roughness(store=None) -> dict:
    """Fig. 11 and the focal point of Figs. 10-11: per density ratio, z0 (:func:`run_roughness`)
    against u_* of the moving runs, Eq. 47 fitted to it (:func:`analysis.focal_point`), the
    crossing of their u(z) profiles (:func:`focal_crossing`), and the verdict on a focal
    point: ``found`` when the profiles cross and Eq. 47's H_f is within
    :data:`FOCAL_HEIGHT_FACTOR` of the crossing's height, with ``text`` saying why or why not."""
    out = {}
    for s, t in by_density_ratio(store).items():
        moving_runs = t.select(t["transport"])
        results = [moving_runs.result(i) for i in range(len(moving_runs))]
        fits = [run_roughness(r) for r in results]
        ustar = np.sqrt(moving_runs["shields"] * (s - 1.0))
        z0 = np.array([f["z0"] for f in fits])
        focal = analysis.focal_point(ustar, z0)
        cross = focal_crossing(results, ustar)
        found, text = _focal_verdict(cross, focal)
        out[s] = {"ustar": ustar, "z0": z0, "reasons": [f.reason for f in fits], "focal": focal, "crossing": cross,
                  "found": found, "text": text}
    return out


def _focal_verdict(cross: analysis.Fit, focal: analysis.Fit) -> tuple[float, str]:
    """(1 found / 0 none / NaN not measurable, why)."""
    eq47 = (f"Eq. 47: U_f = {focal['velocity']:.3g} sqrt(gd), H_f = {focal['height']:.3g} d" if focal.ok else
            f"Eq. 47: {focal.reason}")
    if not cross.ok:
        if "do not cross" in cross.reason:
            return 0.0, f"none: {cross.reason}; {eq47}"
        return math.nan, cross.reason
    at = f"profiles cross at z = {cross['height']:.3g} d, u = {cross['velocity']:.3g} sqrt(gd)"
    if not focal.ok:
        return 0.0, f"none: {at}, but {eq47}"
    ratio = cross["height"] / focal["height"]
    if 1.0 / FOCAL_HEIGHT_FACTOR <= ratio <= FOCAL_HEIGHT_FACTOR:
        return 1.0, f"{at}; {eq47}"
    return 0.0, f"none: {at}, a factor {max(ratio, 1 / ratio):.2g} from {eq47}"


def exchange(store=None) -> dict:
    """Fig. 14: per run of the ``exchange`` sweep, the decay n_t (:func:`run_exchange_decay`)
    and the fit of Eq. 54 (:func:`analysis.exchange_decay_fit`); and their mean T_ex."""
    st = load(store)
    if "exchange" not in st:
        return {"runs": [], "mean": math.nan, "mean_err": math.nan, "reason": "no exchange sweep in the store"}
    t = st["exchange"].select(st["exchange"].finished)
    runs = []
    for i in range(len(t)):
        fit = analysis.exchange_decay_fit(**run_exchange_decay(t.result(i)))
        runs.append({"shields": float(t["shields"][i]), "density_ratio": float(t["density_ratio"][i]), "fit": fit})
    good = [x["fit"] for x in runs if x["fit"].ok]
    mean, err = analysis.seed_average([f["exchange_time"] for f in good], [f.error("exchange_time") for f in good])
    reason = "" if good else "; ".join(x["fit"].reason for x in runs) or "no finished exchange run"
    return {"runs": runs, "mean": mean, "mean_err": err, "reason": reason, "table": t}


#: The longest lags (√(d/g)) :func:`exchange_by_lag` fits Eq. 54 up to.
EXCHANGE_LAG_SCAN = (100.0, 150.0, 200.0, 300.0, 400.0, 600.0)


def exchange_by_lag(store=None, lags=EXCHANGE_LAG_SCAN) -> list[dict]:
    """Eq. 54 fitted to each exchange run's decay (:func:`run_exchange_decay`) over the lags
    up to each of ``lags`` in turn, and over all of them (``max_lag`` inf): T_ex and n_∞/n_0
    against the range fitted.  For a single exponential they do not depend on it; a slower
    tail makes T_ex grow with the range (and so with the record, whose half is the longest
    lag).  One dict per (run, range): ``shields``, ``max_lag``, ``exchange_time``, its
    error, ``ratio``, ``record``."""
    st = load(store)
    if "exchange" not in st:
        return []
    t = st["exchange"].select(st["exchange"].finished)
    out = []
    for i in range(len(t)):
        d = run_exchange_decay(t.result(i))
        lag, nt, err = (np.asarray(d[k], float) for k in ("lag", "n_t", "n_t_err"))
        for top in (*[x for x in lags if x < lag.max()], math.inf):
            m = lag <= top
            f = analysis.exchange_fit(lag[m], nt[m], err[m] if np.all(np.isfinite(err[m]) & (err[m] > 0)) else None)
            out.append({"shields": float(t["shields"][i]), "max_lag": float(top), "record": float(d["record"]),
                        "exchange_time": f["exchange_time"], "exchange_time_err": f.error("exchange_time"),
                        "ratio": f["ratio"] if f.ok else math.nan})
    return out


#: The averages of w² the hop-height diagnosis compares (:func:`hop_height_by_average`): the
#: grains faster than each of these u (√(gd)), by number (the row's is the first, Sec. V.B's
#: criterion), and by flux (weighted by u) over the first.
HOP_AVERAGE_SPEEDS = (0.5, 1.0, 2.0, 4.0)


def hop_height_by_average(store=None) -> list[dict]:
    """λ g/⟨w²⟩ of Fig. 8 on the run each density ratio s ≥ 10 places at 2 Θ_d
    (:func:`threshold_scale`), with ⟨w²⟩ averaged in each way the paper's words allow (it
    says "the average squared vertical velocity" and not over which grains): by number over
    the grains faster than each of :data:`HOP_AVERAGE_SPEEDS`, and weighted by u over the
    first.  Needs the runs' snapshots (a store, not an archive); one dict per (s, average):
    ``density_ratio``, ``shields``, ``average``, ``w2``, ``lambda``, ``ratio``, ``grains``
    (moving per snapshot)."""
    curves = flux_curves(store)
    out = []
    for s, c in curves["by_s"].items():
        t, i = c["table"], _run_at_twice_threshold(c) if s >= 10.0 else []
        if not i:
            continue
        r = t.result(i[0])
        if r.compact:
            raise ValueError(f"{r.path}: a compact copy keeps no snapshots: diagnose the hop height on the campaign's "
                             "store (--store results/reproduce)")
        snap = r.snapshots()
        vx, vz = np.asarray(snap["vx"], float), np.asarray(snap["vz"], float)
        lam = float(t["lambda"][i[0]])
        row = {"density_ratio": s, "shields": float(t["shields"][i[0]]), "lambda": lam}
        for cut in HOP_AVERAGE_SPEEDS:
            w2, _, grains = analysis.moving_vertical_energy(snap["t"], vx, vz, threshold=cut)
            out.append({**row, "average": f"by number, u > {cut:g}", "w2": w2, "ratio": lam / w2, "grains": grains})
        fast = vx > HOP_AVERAGE_SPEEDS[0]
        w2 = float(np.sum(vz ** 2 * vx * fast) / np.sum(vx * fast)) if fast.any() else math.nan
        out.append({**row, "average": f"by flux, u > {HOP_AVERAGE_SPEEDS[0]:g}", "w2": w2, "ratio": lam / w2,
                    "grains": float(fast.sum(axis=1).mean())})
    return out


#: The ranges (low, high] of √(Θ/Θ_d) over which :func:`mu_ratio_by_range` fits Eq. 38's
#: line: the low part, growing (low 0: from the lowest moving run), every run, and the high
#: part, shrinking.
MU_RATIO_RANGES = ((0.0, 1.3), (0.0, 1.45), (0.0, 1.6), (0.0, math.inf), (1.2, math.inf), (1.35, math.inf),
                   (1.5, math.inf))


def mu_ratio_by_range(store=None, density_ratio: float = 2.0, ranges=MU_RATIO_RANGES) -> list[dict]:
    """μ_s/μ_d of Eq. 38 (:func:`analysis.friction_coefficients`, the ``mu_ratio`` row) fitted
    to the moving runs of one density ratio within each range of √(Θ/Θ_d) (Θ_d the row's
    fit) in turn.  The ratio is read from the line's intercept at √(Θ/Θ_d) = 0, an
    extrapolation: where ū is a line in √(Θ/Θ_d) every range gives the same ratio, and where
    it bends the ratio follows the range.  One dict per range: ``low``, ``high``, ``runs``,
    ``mu_ratio``, ``mu_ratio_err``, ``reason`` (why there is no ratio); [] without a
    threshold."""
    c = flux_curves(store)["by_s"].get(float(density_ratio))
    if c is None or not c["threshold"].ok:
        return []
    td = c["threshold"]["shields_threshold"]
    t = c["table"]
    tr = t.select(t["transport"])
    x = np.sqrt(np.asarray(tr["shields"], float) / td)
    out = []
    for lo, hi in ranges:
        m = (x > lo) & (x <= hi)
        f = analysis.friction_coefficients(tr["shields"][m], tr["n"][m], tr["n_err"][m], tr["u_bar"][m],
                                           tr["u_bar_err"][m], density_ratio, shields_threshold=td)
        out.append({"low": lo, "high": hi, "runs": int(m.sum()), "mu_ratio": f["mu_ratio"] if f.ok else math.nan,
                    "mu_ratio_err": f.error("mu_ratio") if f.ok else math.nan, "reason": f.reason})
    return out


# ---- the headline table --------------------------------------------------------------

def _used_shields(c: dict) -> np.ndarray:
    """The Θ of the transporting runs the flux law is read on (Θ ≥ FLUX_LAW_MIN_RATIO Θ_d)."""
    t, start = c["table"], c["range_from"]
    tr = t.select(t["transport"] & (t["q_sat"] > 0))
    return np.sort(tr["shields"][tr["shields"] >= start]) if np.isfinite(start) else np.empty(0)


def _few_grains(density_ratios, grains) -> str:
    few = [f"s = {s:g}: n A = {g:.2g}" for s, g in zip(density_ratios, grains) if g < MIN_PROFILE_GRAINS]
    return f"from runs with fewer than {MIN_PROFILE_GRAINS:g} moving grains ({'; '.join(few)})" if few else ""


@functools.lru_cache(maxsize=1)
def _column_rows() -> tuple:
    """The column solver's rows of :func:`headlines` (Figs. 1-2), which no store enters: the
    smooth wall, the static beds at d u_*/ν = 0.1 and 100, and the smooth wall fitted over
    the first bed's range; computed once per process (a diagnosis recomputes the headlines
    once per variant of the store)."""
    bed = static_bed_roughness([0.1, 100.0])
    return smooth_wall(), bed, smooth_wall(fit_range=bed["fit_plus"][0])


def headlines(store=None) -> list[Headline]:
    """Every headline result, each as the paper defines it: the paper's value (:data:`PAPER`,
    with its kind and tolerance), ours with its error, the runs it comes from and the
    verdict of :func:`verdict`."""
    st = load(store)
    rows = []

    def add(key, figure, what, ours, err, setup_text, *, reason="", at_least=False, paper=None, band=None,
            caveat=""):
        pv = PAPER[key]
        value = pv.value if paper is None else paper
        band = pv.band if band is None else band
        if value is None or not np.isfinite(value):
            v = f"not measured: the paper's value could not be computed ({reason or 'no input'})"
            value = math.nan
        else:
            v = verdict(ours, err, value, pv.tolerance, at_least=at_least, reason=reason, band=band)
        tol = (f"±{band:.2g}" if band else f"{pv.tolerance:.0%}" if pv.tolerance is not None and band is None else
               "2 sigma") + f": {pv.reason}"
        text = pv.text or (f">= {value:g}" if at_least else "")
        rows.append(Headline(key, figure, what, value, ours, err, setup_text, v, pv.where, text, KINDS[pv.kind], tol,
                             caveat))

    wall, bed, same = _column_rows()
    add("rc_vs_van_driest", "1", "largest u+ difference over u+, Eq. 20 (R_c = 7) vs van Driest",
        wall["relative_difference"], math.nan, "column solver, wall units")
    closure, closure_wide = same["z0_differential"], wall["z0_differential"]
    add("z0_smooth_closure", "2", "z0 u_*/nu at d u_*/nu = 0.1, against the closure over a smooth wall",
        float(bed["z0_plus"][0]), math.nan, "column solver, static bed (tanh phi step)", reason=bed["reasons"][0],
        paper=closure, band=abs(closure - closure_wide),
        caveat=f"fitted over z u_*/nu = {bed['fit_plus'][0][0]:.3g}-{bed['fit_plus'][0][1]:.3g}; the smooth wall "
               f"there: Eq. 20 {closure:.4g}, van Driest {same['z0_vandriest']:.4g}; over "
               f"{SMOOTH_WALL_FIT[0]:g}-{SMOOTH_WALL_FIT[1]:g}: Eq. 20 {closure_wide:.4g}, van Driest "
               f"{wall['z0_vandriest']:.4g}")
    add("z0_smooth", "2", "z0 u_*/nu at d u_*/nu = 0.1, against the classical value", float(bed["z0_plus"][0]),
        math.nan, "column solver, static bed (tanh phi step)", reason=bed["reasons"][0])
    add("z0_rough", "2", "z0/d at d u_*/nu = 100", float(bed["z0"][1]), math.nan,
        "column solver, static bed (tanh phi step)", reason=bed["reasons"][1])

    curves = flux_curves(st)
    by_s = curves["by_s"]
    fr = friction(st, curves)
    water, air = by_s.get(2.0), by_s.get(2000.0)
    no_runs = "no runs at this density ratio"

    # Fig. 5: the flux law, as the paper reads it
    if water is not None:
        lin, used = water["linearity"], _used_shields(water)
        phi = float(np.nanmean(water["table"]["phi_bed"]))
        eq40 = analysis.flux_linearity(used, analysis.bed_load_flux(used, 0.12, 1.0, 6.0, phi), None, 1.5) \
            if len(used) >= 4 else None
        add("flux_linearity_water", "5a", "relative change of the slope of q_sat/sqrt(Theta) over Theta >= 2 Theta_d",
            lin["slope_change"], lin.error("slope_change"), setup(water["table"]), reason=lin.reason,
            band=abs(eq40["slope_change"]) if eq40 is not None and eq40.ok else 0.0,
            caveat="; ".join(x for x in (
                water["range_note"], f"the line's zero (Eq. 41's Theta_d): {lin['zero']:.3g} +- {lin.error('zero'):.2g}; "
                f"Eq. 40 with the paper's values bends it by {eq40['slope_change']:.3g} on the same Theta"
                if lin.ok and eq40 is not None else "") if x))
        th, mu = water["threshold"], fr[2.0]["fit"] if 2.0 in fr else None
        exp = water["exponent"]
        model, model_err, why = math.nan, math.nan, exp.reason
        if th.ok and mu is not None and np.isfinite(mu["mu_ratio"]) and mu["mu_ratio"] > 1 and len(used) >= 2:
            p = np.array([th["shields_threshold"], mu["mu_ratio"]])
            cov = np.diag([th.error("shields_threshold"), mu.error("mu_ratio")]) ** 2

            def f(v):
                return _model_exponent(used, v[0], 1.0 / math.sqrt(v[1]))

            model, model_err = f(p), analysis._propagate(f, p, cov)
        elif not why:
            why = f"no mu_s/mu_d from u_bar: {mu.reason if mu is not None else 'no fit'}"
        paper_eq40 = _model_exponent(used, 0.12, math.sqrt(1.0 / 6.0)) if len(used) >= 2 else math.nan
        add("local_exponent_water", "5a", "local exponent beta of q_sat ~ Theta^(beta-1) (Theta - Theta_d), "
            "Theta >= 2 Theta_d, s = 2", exp["exponent"],
            math.hypot(exp.error("exponent"), model_err) if np.isfinite(model_err) else exp.error("exponent"),
            setup(water["table"]), reason=why, paper=model, band=0.0,
            caveat=(f"Eq. 40 at our Theta_d = {th['shields_threshold']:.3g} and mu_s/mu_d = {mu['mu_ratio']:.3g}: "
                    f"{model:.3g} +- {model_err:.2g}; " if np.isfinite(model) else "")
            + f"Eq. 40 at the paper's values (0.12, 6): {paper_eq40:.3g}; ours +- {exp.error('exponent'):.2g}")
    else:
        for key, fig in (("flux_linearity_water", "5a"), ("local_exponent_water", "5a")):
            add(key, fig, "the flux law, s = 2", math.nan, math.nan, "no runs", reason=no_runs, paper=0.0)
    if air is not None:
        lin = air["linearity"]
        add("flux_linearity_air", "5b", "relative change of the slope of q_sat over Theta >= 2 Theta_d, s = 2000",
            lin["slope_change"], lin.error("slope_change"), setup(air["table"]), reason=lin.reason,
            caveat="; ".join(x for x in (air["range_note"], f"the line's zero: {lin['zero']:.3g} +- "
                                                           f"{lin.error('zero'):.2g}" if lin.ok else "") if x))
    else:
        add("flux_linearity_air", "5b", "the flux law, s = 2000", math.nan, math.nan, "no runs", reason=no_runs)

    for key, c, fig, what in (("threshold_water", water, "5a, 6", "Theta_d at s = 2 (Eq. 40 fitted to every moving run)"),
                              ("threshold_air", air, "5b, 6",
                               "Theta_d at s = 2000 (flux law with a free zero, every moving run)")):
        if c is None:
            add(key, fig, what, math.nan, math.nan, "no runs", reason=no_runs)
            continue
        th = c["threshold"]
        notes = [f"beta = {th['exponent']:.3g} +- {th.error('exponent'):.2g}"] \
            if "exponent" in th.values and th.ok else []
        add(key, fig, what, th["shields_threshold"] if th.ok else math.nan,
            th.error("shields_threshold") if th.ok else math.nan, setup(c["table"]),
            reason=th.reason, caveat="; ".join(notes + [walk_bracket_text(c["table"])]))
    ends = threshold_endpoints(curves)
    add("threshold_trend", "6", "exponent of Theta_d ~ s^a through s = 2 and 2000", ends["exponent"],
        ends["error"], f"{np.isfinite(curves['threshold']).sum()} density ratio(s)", reason=ends["reason"],
        caveat=ends["note"])

    # Figs. 7-8: the transport layer
    if water is not None:
        lam = water["table"]["lambda"][water["table"]["transport"]]
        su = setup(water["table"])
        pv = PAPER["lambda_water"]
        rows.append(Headline("lambda_water", "7a", "lambda range in water (d)", pv.value, float(np.nanmean(lam))
                             if len(lam) else math.nan, math.nan, su,
                             (f"agrees: {np.nanmin(lam):.2g}-{np.nanmax(lam):.2g} d within 0.3-1.5 d"
                              if len(lam) and np.nanmin(lam) >= 0.3 and np.nanmax(lam) <= 1.5 else
                              f"differs: {np.nanmin(lam):.2g}-{np.nanmax(lam):.2g} d, not within 0.3-1.5 d")
                             if len(lam) else "not measured: no moving run", pv.where, pv.text, KINDS[pv.kind],
                             f"0.3-1.5 d: {pv.reason}"))
    if air is not None:
        lam = air["table"]["lambda"][air["table"]["transport"]]
        add("lambda_air", "7b", "mean lambda in air (d)", float(np.nanmean(lam)) if len(lam) else math.nan,
            float(np.nanstd(lam) / math.sqrt(len(lam))) if len(lam) > 1 else math.nan, setup(air["table"]),
            reason="no moving run")
    layers = transport_layers(st, curves)
    sc = layers["scaling"]
    big = layers["density_ratio"] >= 100.0
    add("lambda_exponent", "8", "exponent of lambda ~ s^b for s >= 100 (at Theta = 2 Theta_d)", sc["exponent"],
        sc.error("exponent"), f"{int(big.sum())} density ratio(s)", reason=sc.reason,
        caveat="; ".join(x for x in [_few_grains(layers["density_ratio"][big], layers["moving_grains"][big])]
                         + [n for x, n in layers["scale_notes"] if x >= 100.0] if x))
    hop = (layers["density_ratio"] >= 10.0) & np.isfinite(layers["w2"]) & (layers["w2"] > 0)
    ratio = layers["lambda"][hop] / layers["w2"][hop]
    ok = np.isfinite(ratio) & (ratio > 0)
    gm = float(np.exp(np.mean(np.log(ratio[ok])))) if ok.any() else math.nan
    gme = gm * float(np.std(np.log(ratio[ok]), ddof=1)) / math.sqrt(ok.sum()) if ok.sum() > 1 else math.nan
    add("hop_height", "8", "lambda g/<w^2> over the moving grains (u > sqrt(gd)/2), s >= 10, at Theta = 2 Theta_d",
        gm, gme, f"{int(ok.sum())} density ratio(s)", reason="no density ratio >= 10 with moving grains",
        caveat="; ".join(x for x in [_few_grains(layers["density_ratio"][hop], layers["moving_grains"][hop])]
                         + [n for x, n in layers["scale_notes"] if x >= 10.0] if x))

    # Figs. 10-11: the focal point
    rough = roughness(st)
    for key, s, fig in (("focal_air", 2000.0, "10b, 11"), ("focal_water", 2.0, "10a, 11")):
        pv = PAPER[key]
        if s not in rough:
            add(key, fig, "focal point", math.nan, math.nan, "no runs", reason="no runs")
            continue
        found, text = rough[s]["found"], rough[s]["text"]
        why = "; ".join(sorted({r for r in rough[s]["reasons"] if r}))
        v = ((("agrees: " if found == pv.value else "differs: ") + text) if np.isfinite(found) else
             f"not measured: {text}" + (f" (z0: {why})" if why else ""))
        rows.append(Headline(key, fig, "focal point: a crossing of u(z) that Eq. 47 places (1 = found, 0 = none)",
                             pv.value, found, math.nan, setup(by_density_ratio(st)[s]), v, pv.where, pv.text,
                             KINDS[pv.kind], pv.reason))

    # Figs. 12-13: friction coefficients and the grain velocity
    for key, s, fig in (("mu_d_water", 2.0, "12"), ("mu_d_air", 2000.0, "12")):
        f = fr.get(s)
        add(key, fig, f"mu_d from n (Eq. 39), s = {s:g}", f["fit"]["mu_d"] if f else math.nan,
            f["fit"].error("mu_d") if f else math.nan, setup(by_s[s]["table"]) if f else "no runs",
            reason=f["fit"].reason if f else "no runs")
    span = f"{UBAR_RATIO_RANGE[0]:g} < sqrt(Theta/Theta_d) <= {UBAR_RATIO_RANGE[1]:g}"
    for key, s in (("ubar_log_slope_water", 2.0), ("ubar_log_slope_air", 2000.0)):
        f = fr.get(s)
        if f is None:
            add(key, "13", f"d ln u_bar / d ln u_*, s = {s:g}", math.nan, math.nan, "no runs", reason=no_runs,
                paper=0.0)
            continue
        ls, eq38 = f["log_slope"], f["eq38_log_slope"]
        add(key, "13", f"d ln u_bar / d ln u_* over {span}, s = {s:g}", ls["exponent"], ls.error("exponent"),
            setup(by_s[s]["table"]) + f"; {ls.n_points} run(s) in range", reason=ls.reason or "no run in range",
            paper=eq38 if key.endswith("water") else None, band=0.5 * eq38 if np.isfinite(eq38) else 0.0,
            caveat="; ".join(x for x in (f"Eq. 38 (mu_s = 6 mu_d) on the same points: {eq38:.3g}", f["scale_note"])
                             if x))
    if 2.0 in fr:
        add("mu_ratio", "13", "mu_s/mu_d from u_bar (Eq. 38), s = 2", fr[2.0]["fit"]["mu_ratio"],
            fr[2.0]["fit"].error("mu_ratio"), setup(by_s[2.0]["table"]), reason=fr[2.0]["fit"].reason)

    # Fig. 14: the exchange time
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
