"""Pure analysis functions: arrays in, numbers out (no file I/O).

Used by the runner (steadiness, block errors), the result builder and
notebooks.  Equation numbers refer to Durán, Andreotti & Claudin, Phys. Fluids
24, 103306 (2012).  Unless stated, quantities are in code units (d, g, ρ_p).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import curve_fit

from . import blocking, column
from .packing import surface_height  # noqa: F401  (part of this module's interface)

__all__ = [
    "block_means",
    "mean_and_error",
    "steady_start",
    "surface_height",
    "saturated_flux",
    "moving_grains",
    "moving_grains_with_errors",
    "time_averaged_bin_sums",
    "flux_density",
    "mean_vertical_energy",
    "moving_vertical_energy",
    "log_layer_roughness",
    "transport_layer",
    "roughness_length",
    "terminal_velocity",
    "exchange_decay",
    "bed_sorting",
]


def block_means(t, x, block: float, t0: float | None = None, t1: float | None = None):
    """Means of ``x`` over consecutive blocks of duration ``block`` in [t0, t1).

    Returns
    -------
    starts, means : ndarray
        Start time of each complete block and its mean (blocks without samples are dropped).
    """
    t, x = np.asarray(t, float), np.asarray(x, float)
    if block <= 0:
        raise ValueError(f"block = {block!r} must be > 0")
    t0 = t[0] if t0 is None else t0
    if t1 is None:  # the last sample stands for one sampling interval
        t1 = t[-1] + (t[-1] - t[-2] if len(t) > 1 else 0.0) + 1e-12 * max(1.0, abs(t[-1]))
    n = int(math.floor((t1 - t0) / block + 1e-9))
    starts, means = [], []
    for i in range(n):
        a = t0 + i * block
        m = (t >= a) & (t < a + block)
        if m.any():
            starts.append(a)
            means.append(x[m].mean())
    return np.array(starts), np.array(means)


def mean_and_error(t, x, block: float, t0: float | None = None, t1: float | None = None):
    """Time average of ``x`` over [t0, t1) and its standard error.

    The error is :func:`sedtrans.blocking.window`'s: blocking of the samples, grown until
    the estimate plateaus (a lower bound when it does not; call that function for the
    correlation time and the plateau flag).  Returns (mean, standard error, number of
    complete blocks of duration ``block`` in the window, the unit of the run's steadiness
    test and of :data:`sedtrans.scene.MIN_TARGET_BLOCKS`); NaN without samples.
    """
    _, means = block_means(t, x, block, t0, t1)
    t, x = np.asarray(t, float), np.asarray(x, float)
    if len(means) == 0:
        return math.nan, math.nan, 0
    w = blocking.window(t, x, t[0] if t0 is None else t0, t1)
    return w.mean, w.error, len(means)


def steady_start(t, x, block: float, min_transient: float = 0.0, min_blocks: int = 8,
                 threshold: float = 2.0):
    """Start of the statistically steady part of a time series (drift test).

    The series is cut into blocks of duration ``block``.  Candidate start times
    are the block boundaries at or after ``min_transient``; the first candidate
    after which the block means show no significant linear trend (least-squares
    slope within ``threshold`` standard errors of zero) over at least
    ``min_blocks`` blocks is returned.

    Returns
    -------
    float or None
        The start time, or None when no candidate passes yet.
    """
    starts, means = block_means(t, x, block)
    for i in range(len(starts)):
        if starts[i] < min_transient - 1e-9:
            continue
        tb, xb = starts[i:], means[i:]
        if len(xb) < min_blocks:
            return None
        A = np.vstack([tb - tb.mean(), np.ones_like(tb)]).T
        coef, res, *_ = np.linalg.lstsq(A, xb, rcond=None)
        dof = len(xb) - 2
        resid = xb - A @ coef
        s2 = float(resid @ resid) / dof
        se = math.sqrt(s2 / float(np.sum((tb - tb.mean()) ** 2)))
        if se == 0.0 and coef[0] == 0.0 or abs(coef[0]) <= threshold * se:
            return float(starts[i])
    return None


def saturated_flux(sum_volume_velocity, area: float, phi_bed: float, density_ratio: float):
    """Eq. 29, q = Σ_p V_p u_p / (A φ_b), made dimensionless by d √((s−1) g d) (Fig. 5)."""
    return np.asarray(sum_volume_velocity) / (area * phi_bed) / math.sqrt(density_ratio - 1.0)


def moving_grains(sum_u, sum_u2, area: float):
    """Eqs. 32-33: number of moving grains per unit area n = (Σu)²/(A Σu²) and their
    mean velocity ū = Σu²/Σu, from (time-averaged) sums over the grains."""
    sum_u, sum_u2 = float(sum_u), float(sum_u2)
    if sum_u2 <= 0.0 or sum_u == 0.0:
        return 0.0, 0.0
    return sum_u**2 / (area * sum_u2), sum_u2 / sum_u


def moving_grains_with_errors(t, sum_u, sum_u2, area: float, t0: float, t1: float):
    """n and ū of Eqs. 32-33 from the time averages of Σu and Σu² over [t0, t1), and their
    standard errors.

    Returns (n, n_err, u_bar, u_bar_err); NaN without samples.

    Notes
    -----
    n = S1²/(A S2) and ū = S2/S1 of the window means S1 = ⟨Σu⟩, S2 = ⟨Σu²⟩; their errors
    are those of the window means (:func:`sedtrans.blocking.window`) of the linearised
    series n (2 Σu/S1 − Σu²/S2) and ū (Σu²/S2 − Σu/S1) (the delta method: a ratio's
    fluctuations, with the correlations of both sums).
    """
    t, su, su2 = (np.asarray(a, float) for a in (t, sum_u, sum_u2))
    win = (t >= t0 - 1e-9) & (t < t1 + 1e-9)     # the record at t1 included, as for the profiles
    if not win.any():
        return math.nan, math.nan, math.nan, math.nan
    tw, s1, s2 = t[win], su[win], su2[win]
    S1, S2 = float(s1.mean()), float(s2.mean())
    n, u = moving_grains(S1, S2, area)
    if S1 == 0.0 or S2 <= 0.0:
        return n, math.nan, u, math.nan
    dt = float(np.median(np.diff(tw))) if len(tw) > 1 else 1.0
    n_err = blocking.window_mean(n * (2.0 * s1 / S1 - s2 / S2), dt).error
    u_err = blocking.window_mean(u * (s2 / S2 - s1 / S1), dt).error
    return n, n_err, u, u_err


def time_averaged_bin_sums(count, *means):
    """Time averages of per-bin sums from centre-binned records (LIGGGHTS ``fix ave/spatial``
    with ``norm all``): each record holds per bin the mean count over its samples and the
    per-grain means of the values, so count x mean is the sample average of the bin sum,
    exactly; the average over records of those products is the time average of the sum.
    (Averaging counts and means separately and multiplying them is not: it lost 1-13% of
    ∫ϑ dz against q_sat, issue 7.)

    Parameters
    ----------
    count : array (nrecords, nbins)
    means : arrays (nrecords, nbins)

    Returns
    -------
    list of ndarray (nbins,), one per array of means.
    """
    c = np.asarray(count, float)
    return [(c * np.asarray(m, float)).mean(axis=0) for m in means]


def flux_density(sum_volume_u, area: float, phi_bed: float, bin_width: float, density_ratio: float):
    """ϑ(z), the flux per unit height (Sec. III.C, ∫ϑ dz = q_sat of Eq. 29), in √((s−1) g d),
    from the time-averaged Σ V u per bin of width ``bin_width``."""
    return np.asarray(sum_volume_u, float) / (area * phi_bed * bin_width) / math.sqrt(density_ratio - 1.0)


def mean_vertical_energy(z, sum_volume_w2, sum_volume) -> float:
    """⟨w²⟩ of the grains above z = 0, volume-weighted (Fig. 8), from per-bin sums; NaN without grains."""
    z = np.asarray(z, float)
    up = z >= 0
    total = float(np.sum(np.asarray(sum_volume, float)[up]))
    return float(np.sum(np.asarray(sum_volume_w2, float)[up]) / total) if total > 0 else math.nan


def moving_vertical_energy(t, vx, vz, threshold: float = 0.5):
    """⟨(w^p)²⟩ of Fig. 8 over the moving grains, from snapshots.

    The moving grains are those with u > ``threshold`` √(gd) at a snapshot: the paper's own
    criterion for "the grains inside the transport layer" (Sec. V.B, √(gd)/2, Eq. 53).

    Parameters
    ----------
    t : array (ns,)
        Snapshot times (equally spaced).
    vx, vz : arrays (ns, N)
        Horizontal and vertical velocity of every grain (√(gd)).

    Returns
    -------
    (w2, w2_err, moving) : floats
        Σ w² / Σ 1 over the moving grains of every snapshot (g d), its standard error
        (:func:`sedtrans.blocking.window` of the linearised per-snapshot series, a lower
        bound without a plateau) and the mean number of moving grains per snapshot; NaN
        without moving grains.
    """
    vx, vz = np.asarray(vx, float), np.asarray(vz, float)
    if vx.shape != vz.shape or vx.ndim != 2:
        raise ValueError(f"vx and vz must be two (snapshots, grains) arrays of one shape, got {vx.shape}, {vz.shape}")
    moving = vx > threshold
    count = moving.sum(axis=1).astype(float)
    energy = np.where(moving, vz * vz, 0.0).sum(axis=1)
    if count.sum() == 0:
        return math.nan, math.nan, 0.0
    w2 = float(energy.sum() / count.sum())
    err = blocking.window(np.asarray(t, float), (energy - w2 * count) / count.mean()).error if len(t) > 1 else math.nan
    return w2, err, float(count.mean())


#: The log layer of a run starts where the grains carry less than this fraction of the
#: imposed stress (Eq. 16: there τ^f = ρ_f u_*² to 1%)...
CLEAR_FRACTION = 0.01
#: ... and at least this high above z = 0 (d), clear of the transport layer of bed load,
#: which is about 1 d thick (Sec. III.C) ...
CLEAR_MIN_HEIGHT = 2.0
#: ... and at least this high (d): the mixing length there is within a few per cent of
#: κ z (Eq. 20, Fig. 1) ...
LOG_MIN_START = 5.0
#: ... and the fit spans one decade of height from that start (or up to the column top).
LOG_DECADE = 10.0
#: With the viscosity given, the log region starts no lower than this many viscous lengths
#: ν/u_* above z = 0: the buffer layer ends near z u_*/ν ≈ 30-50 over a smooth wall (Pope,
#: Turbulent Flows, Sec. 7.1.4; Fig. 1), and at R_e = 10, Θ = 0.12 that is 14 d.
LOG_MIN_WALL_UNITS = 50.0


def log_layer_roughness(z, u, tau_p, ustar: float, rho_f: float, kappa: float, nu: float = 0.0) -> float:
    """z0 of a run's time-averaged profile (Figs. 2, 11): the log law fitted
    (:func:`roughness_length`) over one decade from the first height above the grains and
    the buffer layer (see :data:`CLEAR_FRACTION`, :data:`CLEAR_MIN_HEIGHT`,
    :data:`LOG_MIN_START`, :data:`LOG_MIN_WALL_UNITS`; ``nu`` the kinematic viscosity).

    ``z`` from the reference height, ``tau_p`` in the units of ρ_f u_*².  NaN when there
    is no such height (still fluid, or grains up to the top of the column).
    """
    z, u, tau_p = (np.asarray(a, float) for a in (z, u, tau_p))
    T = rho_f * ustar**2
    if not T > 0:
        return math.nan
    clear = np.nonzero((tau_p <= CLEAR_FRACTION * T) & (z > CLEAR_MIN_HEIGHT))[0]
    if len(clear) == 0:
        return math.nan
    start = max(z[clear[0]], LOG_MIN_START, LOG_MIN_WALL_UNITS * nu / ustar)
    if start >= z[-1]:
        return math.nan
    return roughness_length(z, u, ustar, start, min(LOG_DECADE * start, z[-1]), kappa)


def transport_layer(z, flux_density):
    """Eq. 30: centre z̄ and thickness λ of the transport layer.

    ``z`` is measured from the reference height (φ = φ_b/2); the integrals run
    over z ≥ 0 and are divided by the whole flux q_sat = ∫ϑ dz, as in the paper.
    Returns (z̄, λ); NaN without flux.
    """
    z, f = np.asarray(z, float), np.asarray(flux_density, float)
    q = np.trapezoid(f, z)
    if not q > 0:
        return math.nan, math.nan
    up = z >= 0
    zbar = np.trapezoid(z[up] * f[up], z[up]) / q
    lam2 = np.trapezoid((z[up] - zbar) ** 2 * f[up], z[up]) / q
    return float(zbar), float(math.sqrt(max(lam2, 0.0)))


def roughness_length(z, u, ustar: float, zmin: float, zmax: float, kappa: float) -> float:
    """Hydrodynamic roughness z0 of the log law u = (u_*/κ) ln(z/z0), fitted over
    zmin <= z <= zmax (z from the reference height): the geometric mean of
    z exp(-κu/u_*)."""
    z, u = np.asarray(z, float), np.asarray(u, float)
    m = (z >= zmin) & (z <= zmax) & (z > 0)
    if ustar <= 0 or not m.any():
        return math.nan
    return float(np.exp(np.mean(np.log(z[m]) - kappa * u[m] / ustar)))


def terminal_velocity(density_ratio: float, nu: float, diameter: float = 1.0, g: float = 1.0,
                      cd_inf: float = 0.5, Ru_c: float = 24.0) -> float:
    """Settling velocity in still fluid from Eqs. 3-4 and the buoyant weight.

    Drag balances (ρ_p − ρ_f) g π d³/6: (π/8) ρ_f d² C_d w² = (ρ_p − ρ_f) g π d³/6, i.e.
    C_d w² = (4/3)(s − 1) g d.  With Eq. 4, C_d w² = (√C_d^∞ w + √(R_u^c ν w/d))², so
    y = √w solves √C_d^∞ y² + √(R_u^c ν/d) y − √((4/3)(s−1) g d) = 0.
    """
    a = math.sqrt(cd_inf)
    b = math.sqrt(Ru_c * nu / diameter)
    c = math.sqrt(4.0 / 3.0 * (density_ratio - 1.0) * g * diameter)
    y = c / b if a == 0.0 else (-b + math.sqrt(b * b + 4.0 * a * c)) / (2.0 * a)
    return y * y


def exchange_decay(t, u_snapshots, area: float, threshold: float = 0.5):
    """Eq. 53: density n_t of the grains moving at t = 0 that are still moving at t.

    Parameters
    ----------
    t : array (ns,)
        Snapshot times.
    u_snapshots : array (ns, N)
        Horizontal velocity of every grain at every snapshot (same grain order).
    threshold : float
        Grains with u > threshold √(gd) at the first snapshot form the ensemble E
        (the paper uses √(gd)/2).

    Returns
    -------
    t - t[0], n_t : ndarray
    """
    u = np.asarray(u_snapshots, float)
    ens = u[0] > threshold
    s1 = u[:, ens].sum(axis=1)
    s2 = (u[:, ens] ** 2).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        nt = np.where(s2 > 0, s1**2 / (area * s2), 0.0)
    return np.asarray(t) - t[0], nt


def bed_sorting(z, diameter, top_fraction: float = 0.15):
    """How a polydisperse bed has sorted and packed, from one snapshot: the mean diameter
    of the highest ``top_fraction`` of the grains (by centre height) and the median
    centre height.  Over a run, a rising first value is a surface coarsening (larger
    grains sorted upwards, as in bed load), a falling second one a compaction (docs/numerics.md,
    "The bed": both drift for hundreds of sqrt(d/g), while the bed-load flux of
    a flat bed stays level).

    Parameters
    ----------
    z, diameter : array (N,)
        Centre heights and diameters of the mobile grains (d).
    top_fraction : float in (0, 1]

    Returns
    -------
    (d_top, z_median) : floats, in d
    """
    z, diameter = np.asarray(z, float), np.asarray(diameter, float)
    if z.shape != diameter.shape or z.ndim != 1 or z.size == 0:
        raise ValueError(f"z and diameter must be two 1D arrays of the same nonzero length, got {z.shape} "
                         f"and {diameter.shape}")
    if not 0.0 < top_fraction <= 1.0:
        raise ValueError(f"top_fraction = {top_fraction!r} must be in (0, 1]")
    k = max(1, int(round(top_fraction * z.size)))
    top = np.argpartition(z, z.size - k)[z.size - k:]
    return float(diameter[top].mean()), float(np.median(z))


# ===========================================================================
# The paper's analysis (issue 10): thresholds, friction coefficients, roughness and
# focal point, rescaled profiles, exchange time, the simple models of Sec. IV and
# their fits.  Every function takes arrays and returns numbers or a :class:`Fit`;
# a fit that cannot be made returns NaN values and says why in ``Fit.reason``.
# Code units throughout (Table I): Θ dimensionless, n in 1/d², ū and u in √(gd),
# q_sat in d √((s−1) g d) (Fig. 5), lengths in d, times in √(d/g).


__all__ += [
    "Fit",
    "seed_average",
    "weighted_line",
    "power_law_fit",
    "threshold_velocity",
    "bed_load_grain_velocity",
    "moving_grain_density",
    "bed_load_flux",
    "saltation_flux",
    "saturation_time",
    "fit_saltation_flux",
    "fit_bed_load_flux",
    "fit_rescaled_flux",
    "dynamic_threshold",
    "fit_moving_grains",
    "fit_grain_velocity",
    "friction_coefficients",
    "transport_layer_scaling",
    "log_layer_fit",
    "profile_roughness",
    "focal_point",
    "profile_crossing",
    "shear_velocity_ratio",
    "select_by_ratio",
    "stress_over_threshold",
    "velocity_over_threshold",
    "velocity_at_max_transport",
    "threshold_height",
    "exchange_decay_averaged",
    "exchange_fit",
    "exchange_time",
    "exchange_decay_fit",
    "failed_fit",
    "CD_INF",
    "KAPPA",
    "CLEAR_FRACTION",
    "CLEAR_MIN_HEIGHT",
    "LOG_MIN_START",
    "LOG_DECADE",
    "LOG_MIN_WALL_UNITS",
    "LOG_SLOPE_TOLERANCE",
    "FOCAL_SIGNIFICANCE",
    "FOCAL_MIN_R2",
    "CROSSING_MAX_SPREAD",
    "MIN_ENSEMBLE",
    "EXCHANGE_MIN_RECORD",
    "weighted_polynomial",
    "flux_exponent",
    "flux_linearity",
    "fit_flux_law",
]

#: The solver's constants the models use, as module constants read from the solver when
#: first asked for (the library loads on first use): ``CD_INF``, C_d^∞ of Eq. 4 used by the
#: simple models (Eqs. 34-51 neglect the Reynolds dependence of the drag; the paper's 0.5),
#: and ``KAPPA``, von Kármán's constant of Eqs. 20 and 47 (the paper's 0.4).  A function's
#: ``cd_inf`` or ``kappa`` left None is the solver's.
_SOLVER_CONSTANTS = {"CD_INF": "cd_inf", "KAPPA": "kappa"}


def __getattr__(name: str):
    if name in _SOLVER_CONSTANTS:
        return getattr(column.ColumnParams, _SOLVER_CONSTANTS[name])
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _solver_value(name: str, given: float | None) -> float:
    """``given``, or the column solver's default of parameter ``name`` (``cd_inf``, ``kappa``)."""
    return getattr(column.ColumnParams, name) if given is None else given


#: A log region is one where u grows as (u_*/κ_fit) ln z with κ_fit within this relative
#: distance of κ (the turbulent stress carries ρ_f u_*² there, Eq. 19 with ℓ = κ z).
LOG_SLOPE_TOLERANCE = 0.1
#: A focal point (Eq. 47) needs z0 to grow with u_* by more than this many standard
#: errors of U_f ...
FOCAL_SIGNIFICANCE = 2.0
#: ... and ln z0 to follow the line in 1/u_* with at least this coefficient of
#: determination (the paper: below s ≈ 10, "Eq. (47) does not reproduce the data").
FOCAL_MIN_R2 = 0.8
#: The crossing of the velocity profiles (Fig. 10b) is a focal point when the relative
#: spread of u across the profiles there is below this fraction of the relative spread of
#: their u_* (profiles proportional to u_* have exactly that spread everywhere).
CROSSING_MAX_SPREAD = 0.25
#: Fewest initially moving grains for an exchange-time fit (Eq. 53): with fewer, n_t is
#: a staircase of single grains stopping, not a decay.
MIN_ENSEMBLE = 10
#: T_ex is measured only on a record of at least this many decay times: each time origin
#: of Eq. 53 needs its lags to reach several T_ex (n_∞ of Eq. 54 is the tail), and the
#: origins then average over a few independent stretches only (issue: 50-65 sqrt(d/g) of
#: record gave lags below the time measured).
EXCHANGE_MIN_RECORD = 10.0


@dataclass(frozen=True)
class Fit:
    """The outcome of a fit: best values and standard errors by name.

    Attributes
    ----------
    form : str
        The fitted form, with its equation.
    values, errors : dict
        Best value and standard error of each parameter or derived quantity.
    n_points : int
        Points that entered the fit.
    chi2_red : float
        χ²/(points − parameters) with the given errors (NaN without errors or
        degrees of freedom).  When it exceeds 1 the errors are scaled by
        √χ²_red (the Birge ratio), so that scatter beyond the error bars (seeds,
        box size) widens the result instead of being ignored.
    reason : str
        Empty when every value is meaningful; otherwise why some or all are NaN
        (or, for a value kept, what is wrong with it).
    """

    form: str
    values: dict
    errors: dict
    n_points: int
    chi2_red: float = math.nan
    reason: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.reason

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def error(self, name: str) -> float:
        return self.errors[name]

    def __repr__(self) -> str:
        body = ", ".join(f"{k}={v:.4g}±{self.errors.get(k, math.nan):.2g}" for k, v in self.values.items())
        return f"Fit({self.form}: {body}; n={self.n_points}" + (f"; {self.reason}" if self.reason else "") + ")"


def failed_fit(form: str, names, n_points: int, reason: str) -> Fit:
    return Fit(form, {k: math.nan for k in names}, {k: math.nan for k in names}, n_points, math.nan, reason)


def _clean(*arrays, positive: int | None = None):
    """The arrays as floats, keeping the entries finite in all (NaN errors count as absent
    errors) and, with ``positive=i``, > 0 in array i."""
    arrs = [np.atleast_1d(np.asarray(a, float)) for a in arrays]
    keep = np.ones(len(arrs[0]), bool)
    for a in arrs[:2]:
        keep &= np.isfinite(a)
    if positive is not None:
        keep &= arrs[positive] > 0
    return [a[keep] for a in arrs], keep


def _errors_or_none(err, n):
    if err is None:
        return None
    e = np.asarray(err, float)
    return e if len(e) == n and np.all(np.isfinite(e)) and np.all(e > 0) else None


def _propagate(f, p, cov):
    """Standard error of f(p) from the covariance of p (delta method, numerical gradient)."""
    p = np.asarray(p, float)
    grad = np.empty(len(p))
    for i in range(len(p)):
        h = 1e-6 * max(abs(p[i]), 1e-12)
        up, dn = p.copy(), p.copy()
        up[i] += h
        dn[i] -= h
        grad[i] = (f(up) - f(dn)) / (2 * h)
    var = float(grad @ cov @ grad)
    return math.sqrt(var) if var >= 0 and np.all(np.isfinite(cov)) else math.nan


def _curve_fit(model, x, y, e, p0, bounds):
    """scipy.optimize.curve_fit weighted by the errors ``e`` (absolute) or unweighted, with
    the covariance scaled by χ²_red when it exceeds 1, as :func:`weighted_line`.
    Returns (parameters, covariance, χ²_red); raises what curve_fit raises."""
    p, cov = curve_fit(model, x, y, p0=p0, sigma=e, absolute_sigma=e is not None, bounds=bounds, maxfev=20000)
    dof = len(y) - len(p0)
    resid = (y - model(x, *p)) / (1.0 if e is None else e)
    chi2 = float(resid @ resid) / dof if e is not None and dof > 0 else math.nan
    return p, (cov * chi2 if chi2 > 1 else cov), chi2


def weighted_polynomial(x, y, yerr=None, degree: int = 1):
    """Least-squares polynomial y = Σ_k c_k x^k (k = 0..degree), weighted by 1/σ² when errors
    are given.

    Parameters
    ----------
    x, y : array_like
    yerr : array_like, optional
        Standard errors of y (all finite and > 0, else the fit is unweighted).
    degree : int

    Returns
    -------
    coef : ndarray (degree + 1,)
        c_0, c_1, ... (ascending powers).
    cov : ndarray
        Their covariance: with errors, (AᵀWA)⁻¹ scaled by χ²_red when χ²_red > 1; without,
        the residual variance times (AᵀA)⁻¹ (NaN with no degree of freedom).
    chi2_red : float

    Notes
    -----
    Minimises Σ (y_i − Σ_k c_k x_i^k)²/σ_i²; the Birge-ratio scaling makes the quoted
    errors cover a scatter larger than the error bars (e.g. seed-to-seed spread).
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    A = np.vander(x, degree + 1, increasing=True)
    e = _errors_or_none(yerr, len(y))
    w = np.ones_like(y) if e is None else 1.0 / e
    coef, *_ = np.linalg.lstsq(A * w[:, None], y * w, rcond=None)
    dof = len(y) - (degree + 1)
    resid = (y - A @ coef) * w
    chi2 = float(resid @ resid)
    with np.errstate(all="ignore"):
        base = np.linalg.inv((A * w[:, None]).T @ (A * w[:, None]))
    if e is None:
        cov = base * (chi2 / dof) if dof > 0 else np.full_like(base, math.nan)
        return coef, cov, math.nan
    chi2_red = chi2 / dof if dof > 0 else math.nan
    return coef, base * max(1.0, chi2_red if dof > 0 else 1.0), chi2_red


def weighted_line(x, y, yerr=None):
    """Least-squares line y = a + b x: :func:`weighted_polynomial` of degree 1, returning
    ((a, b), covariance, χ²_red)."""
    return weighted_polynomial(x, y, yerr, 1)


def seed_average(values, errors=None):
    """Mean of independent runs of one scene (seeds, boxes) and its standard error.

    Parameters
    ----------
    values, errors : array_like
        q_sat (or any summary value) of each run and its within-run error.

    Returns
    -------
    mean, error : float
        The error is the larger of the propagated within-run error √(Σσ_i²)/N and the
        seed-to-seed standard error s/√N (N ≥ 2): the issue found three seeds of one
        scene spread well beyond their within-run errors.  NaN without values.

    Notes
    -----
    mean = Σ x_i / N.
    """
    x = np.asarray(values, float)
    ok = np.isfinite(x)
    x = x[ok]
    if len(x) == 0:
        return math.nan, math.nan
    within = math.nan
    if errors is not None:
        e = np.asarray(errors, float)[ok]
        if np.all(np.isfinite(e)):
            within = math.sqrt(float(np.sum(e**2))) / len(x)
    spread = float(x.std(ddof=1) / math.sqrt(len(x))) if len(x) > 1 else math.nan
    return float(x.mean()), float(np.nanmax([within, spread])) if np.isfinite([within, spread]).any() else math.nan


def power_law_fit(x, y, yerr=None) -> Fit:
    """y = C x^β fitted as a line in log-log (weighted by y/σ_y when errors are given).

    Returns
    -------
    Fit
        ``exponent`` β and ``prefactor`` C; NaN with a reason for fewer than two
        points with x > 0 and y > 0.

    Notes
    -----
    ln y = ln C + β ln x, σ(ln y) = σ_y / y.  Used for the exponents of q_sat in Θ
    (Fig. 5), λ against ρ_p/ρ_f (Fig. 8) and Θ_d against ρ_p/ρ_f (Fig. 6).
    """
    form = "y = C x^beta (log-log line)"
    (x, y, *e), _ = _clean(x, y, *([] if yerr is None else [yerr]), positive=1)
    keep = x > 0
    x, y = x[keep], y[keep]
    e = e[0][keep] if e else None
    if len(x) < 2 or np.ptp(x) == 0:
        return failed_fit(form, ("exponent", "prefactor"), len(x),
                       f"{len(x)} point(s) with x > 0 and y > 0 at distinct x: a power law needs 2")
    try:
        coef, cov, chi2 = weighted_line(np.log(x), np.log(y), None if e is None else e / y)
        if cov[0, 0] < 0 or cov[1, 1] < 0:  # singular up to round-off (NaN: no spread to scale by, kept)
            raise np.linalg.LinAlgError("negative variance")
    except np.linalg.LinAlgError:  # e.g. all weight on one point: a value at zero within its huge relative error
        return failed_fit(form, ("exponent", "prefactor"), len(x),
                          f"the weights (y/sigma_y = {', '.join(f'{v:.3g}' for v in y / e)}) leave the log-log line "
                          "undetermined")
    pre = math.exp(coef[0])
    return Fit(form, {"exponent": float(coef[1]), "prefactor": pre},
               {"exponent": math.sqrt(cov[1, 1]), "prefactor": pre * math.sqrt(cov[0, 0])}, len(x), chi2)


# ---- the simple models of Sec. IV --------------------------------------------

def threshold_velocity(mu_s: float, density_ratio: float, cd_inf: float | None = None) -> float:
    """Fluid velocity at the transport threshold, Eq. 36, in √(gd).

    Notes
    -----
    u_d = √(4 μ_s (ρ_p/ρ_f − 1) g d / (3 C_d^∞)).
    """
    cd_inf = _solver_value("cd_inf", cd_inf)
    return math.sqrt(4.0 * mu_s * (density_ratio - 1.0) / (3.0 * cd_inf))


def bed_load_grain_velocity(shields, shields_threshold: float, mu_d: float, mu_s: float, density_ratio: float,
                            cd_inf: float | None = None):
    """Mean grain velocity of the bed-load model, Eq. 38, in √(gd).

    Notes
    -----
    ū^p = u_d (√(Θ/Θ_d) − √(μ_d/μ_s)), u_d of Eq. 36.
    """
    ud = threshold_velocity(mu_s, density_ratio, cd_inf)
    return ud * (np.sqrt(np.asarray(shields, float) / shields_threshold) - math.sqrt(mu_d / mu_s))


def moving_grain_density(shields, shields_threshold: float, mu_d: float):
    """Moving grains per unit area, Eq. 39 (and Eq. 43), in 1/d²; 0 below threshold.

    Notes
    -----
    n = (Θ − Θ_d) / ((π/6) μ_d d²).
    """
    return np.clip(np.asarray(shields, float) - shields_threshold, 0.0, None) / (math.pi / 6.0 * mu_d)


def bed_load_flux(shields, shields_threshold: float, mu_d: float, mu_s: float, phi_bed: float,
                  cd_inf: float | None = None):
    """Saturated flux of the bed-load model, Eq. 40, in d √((s−1) g d) (Fig. 5); 0 below threshold.

    Notes
    -----
    q_sat = u_d d (Θ − Θ_d)(√(Θ/Θ_d) − √(μ_d/μ_s)) / (φ_b μ_d), with u_d/√((s−1)gd) =
    √(4 μ_s / (3 C_d^∞)) (Eq. 36), so the density ratio drops out in this unit.
    """
    cd_inf = _solver_value("cd_inf", cd_inf)
    th = np.asarray(shields, float)
    ud = math.sqrt(4.0 * mu_s / (3.0 * cd_inf))
    q = ud / (phi_bed * mu_d) * (th - shields_threshold) * (np.sqrt(th / shields_threshold) - math.sqrt(mu_d / mu_s))
    return np.where(th > shields_threshold, q, 0.0)


def saltation_flux(shields, shields_threshold: float, amplitude: float):
    """Saturated flux of the saltation model, Eq. 46, in d √((s−1) g d); 0 below threshold.

    Notes
    -----
    q_sat ∝ (1 − ρ_f/ρ_p) u_d d (Θ − Θ_d): the prefactor is not given by the model,
    so it is the one free ``amplitude`` A of q_sat = A (Θ − Θ_d).
    """
    return amplitude * np.clip(np.asarray(shields, float) - shields_threshold, 0.0, None)


def saturation_time(mu_d: float, mu_s: float, density_ratio: float, cd_inf: float | None = None) -> float:
    """Saturation time of the bed-load model, Eq. 51, in √(d/g).

    Notes
    -----
    T_sat = √(μ_s/μ_d) 2 ρ_p d / (3 C_d^∞ ρ_f u_d), u_d of Eq. 36.
    """
    cd_inf = _solver_value("cd_inf", cd_inf)
    ud = threshold_velocity(mu_s, density_ratio, cd_inf)
    return math.sqrt(mu_s / mu_d) * 2.0 * density_ratio / (3.0 * cd_inf * ud)


# ---- threshold and friction coefficients (Figs. 5, 6, 12, 13) ------------------

def _moving(shields, y, yerr, max_shields):
    """Points with y > 0 (transport) and Θ <= max_shields."""
    cols = [shields, y] + ([] if yerr is None else [yerr])
    (th, yy, *e), _ = _clean(*cols, positive=1)
    keep = th <= (np.inf if max_shields is None else max_shields)
    th, yy = th[keep], yy[keep]
    e = _errors_or_none(e[0][keep], len(yy)) if e else None
    return th, yy, e


def _threshold_line(form, quantity, shields, y, yerr, max_shields, names=("shields_threshold", "amplitude")):
    """A weighted line y = a + b Θ through the runs with y > 0 and where it crosses 0,
    Θ_d = −a/b (delta-method error); a failed :class:`Fit` with the reason when there is
    no transport, fewer than two such runs, or y does not grow with Θ."""
    th, yy, e = _moving(shields, y, yerr, max_shields)
    if len(yy) == 0:
        return failed_fit(form, names, 0, f"no transport: no run with {quantity} > 0, so no threshold to extrapolate to")
    if len(yy) < 2 or np.ptp(th) == 0:
        return failed_fit(form, names, len(yy), f"{len(yy)} run(s) with {quantity} > 0 at distinct Θ: the line needs 2")
    coef, cov, chi2 = weighted_line(th, yy, e)
    if not coef[1] > 0:
        return failed_fit(form, names, len(yy), f"{quantity} does not grow with Θ (slope {coef[1]:.3g}): no threshold")
    t = -coef[0] / coef[1]
    return form, float(t), _propagate(lambda p: -p[0] / p[1], coef, cov), coef, cov, chi2, len(yy)


def fit_saltation_flux(shields, q, q_err=None, max_shields: float | None = None) -> Fit:
    """Θ_d and the amplitude of Eq. 46 from the saturated flux: q_sat = A (Θ − Θ_d).

    Parameters
    ----------
    shields, q, q_err : array_like
        Θ of each run, q_sat and its error (d √((s−1) g d)).  Runs without transport
        (q ≤ 0) do not enter: below threshold the line does not hold.
    max_shields : float, optional
        Fit only Θ ≤ this.

    Returns
    -------
    Fit
        ``shields_threshold`` Θ_d (where the line crosses q = 0, the paper's definition
        of the dynamic threshold, Sec. III.B) and ``amplitude`` A; NaN with a reason for
        no transport or fewer than two moving points.

    Notes
    -----
    A weighted line q = a + b Θ; Θ_d = −a/b, A = b, errors by the delta method from
    the covariance (:func:`weighted_line`).
    """
    return fit_rescaled_flux(shields, q, q_err, 1.0, max_shields)


def fit_rescaled_flux(shields, q, q_err=None, exponent: float = 1.5, max_shields: float | None = None) -> Fit:
    """Θ_d from the rescaled flux of Fig. 5: q_sat/Θ^(β−1) = A (Θ − Θ_d).

    Parameters
    ----------
    exponent : float
        β: 3/2 for bed load (Fig. 5a plots q_sat/√Θ, linear in Θ for q_sat ∝
        √Θ (Θ − Θ_d), the large-Θ form of Eq. 40, Eq. 41), 1 for saltation (Eq. 46,
        :func:`fit_saltation_flux`).

    Returns
    -------
    Fit
        ``shields_threshold`` and ``amplitude`` A; NaN with a reason as
        :func:`fit_saltation_flux`.

    Notes
    -----
    A weighted line of y = q_sat Θ^(1−β) (errors likewise rescaled) against Θ, crossing
    y = 0 at Θ_d.
    """
    th = np.asarray(shields, float)
    scale = np.where(th > 0, th, np.nan) ** (1.0 - exponent)
    form = "q_sat = A (Theta - Theta_d) (Eq. 46)" if exponent == 1.0 else \
        f"q_sat / Theta^{exponent - 1:g} = A (Theta - Theta_d) (Eq. 41, Fig. 5a)"
    fit = _threshold_line(form, "q_sat", th, np.asarray(q, float) * scale,
                          None if q_err is None else np.asarray(q_err, float) * scale, max_shields)
    if isinstance(fit, Fit):
        return fit
    form, t, te, coef, cov, chi2, n = fit
    return Fit(form, {"shields_threshold": t, "amplitude": float(coef[1])},
               {"shields_threshold": te, "amplitude": math.sqrt(cov[1, 1])}, n, chi2)


def _three_parameter_runs(form, names, law, shields, q, q_err, max_shields):
    """The transporting runs (:func:`_moving`) of a three-parameter flux fit, or a failed
    :class:`Fit` saying why there are too few (4 distinct Θ: one degree of freedom)."""
    th, qq, e = _moving(shields, q, q_err, max_shields)
    if len(qq) == 0:
        return failed_fit(form, names, 0, "no transport: no run with q_sat > 0")
    if len(np.unique(th)) < 4:
        return failed_fit(form, names, len(qq), f"{len(np.unique(th))} distinct Θ with transport: {law} has three "
                          "parameters and needs at least 4")
    return th, qq, e


def fit_bed_load_flux(shields, q, q_err=None, phi_bed: float = 0.57, cd_inf: float | None = None,
                      max_shields: float | None = None) -> Fit:
    """Θ_d, μ_d and μ_s of the bed-load model from the saturated flux, Eq. 40.

    Parameters
    ----------
    shields, q, q_err : array_like
        Θ, q_sat and its error (d √((s−1) g d)); runs without transport do not enter.
    phi_bed : float
        φ_b of Eq. 40 (the runs' ``phi_bed``).
    cd_inf : float or None
        C_d^∞ of Eq. 36 (None: the column solver's, the paper's 0.5).

    Returns
    -------
    Fit
        ``shields_threshold``, ``mu_d``, ``mu_s``, ``mu_ratio`` (μ_s/μ_d), and the fitted
        combinations ``amplitude`` A and ``velocity_ratio`` r; NaN with a reason for fewer
        than four moving points (three parameters and one degree of freedom) or a fit
        that does not converge.

    Notes
    -----
    Fitted as q_sat = A (Θ − Θ_d)(√(Θ/Θ_d) − r) (weighted, scipy.optimize.curve_fit,
    0 < Θ_d < max Θ, A > 0, 0 ≤ r < 1), i.e. Eq. 40 with A = √(4μ_s/3C_d^∞)/(φ_b μ_d)
    and r = √(μ_d/μ_s), whence μ_d = 1/(A c r)², μ_s = 1/(A c r²)² with c = φ_b √(3C_d^∞/4).
    """
    cd_inf = _solver_value("cd_inf", cd_inf)
    form = "q_sat = A (Theta - Theta_d)(sqrt(Theta/Theta_d) - r) (Eq. 40)"
    names = ("shields_threshold", "mu_d", "mu_s", "mu_ratio", "amplitude", "velocity_ratio")
    runs = _three_parameter_runs(form, names, "Eq. 40", shields, q, q_err, max_shields)
    if isinstance(runs, Fit):
        return runs
    th, qq, e = runs

    def model(x, t, a, r):
        return a * np.clip(x - t, 0.0, None) * (np.sqrt(x / t) - r)

    lin = fit_saltation_flux(th, qq, e)
    t0 = lin["shields_threshold"] if lin.ok and 0 < lin["shields_threshold"] < th.min() else 0.7 * th.min()
    guess_r = 0.4
    shape = model(th, t0, 1.0, guess_r)
    a0 = float(np.sum(shape * qq) / np.sum(shape**2)) if np.sum(shape**2) > 0 else 1.0
    try:
        p, cov, chi2 = _curve_fit(model, th, qq, e, [t0, max(a0, 1e-6), guess_r],
                                  ([1e-6 * th.min(), 0.0, 0.0], [th.max(), np.inf, 0.999]))
    except (RuntimeError, ValueError) as exc:
        return failed_fit(form, names, len(qq), f"Eq. 40 fit did not converge: {exc}")
    c = phi_bed * math.sqrt(3.0 * cd_inf / 4.0)
    derived = {"mu_d": lambda v: 1.0 / (v[1] * c * v[2]) ** 2,
               "mu_s": lambda v: 1.0 / (v[1] * c * v[2] ** 2) ** 2,
               "mu_ratio": lambda v: 1.0 / v[2] ** 2}
    values = {"shields_threshold": float(p[0]), "amplitude": float(p[1]), "velocity_ratio": float(p[2])}
    errors = {"shields_threshold": math.sqrt(cov[0, 0]), "amplitude": math.sqrt(cov[1, 1]),
              "velocity_ratio": math.sqrt(cov[2, 2])}
    reason = ""
    if p[2] <= 1e-9:
        reason = "r = √(μ_d/μ_s) fitted at 0: the flux gives no finite μ_d, μ_s"
    for k, f in derived.items():
        values[k] = f(p) if not reason else math.nan
        errors[k] = _propagate(f, p, cov) if not reason else math.nan
    return Fit(form, values, errors, len(qq), chi2, reason)


def dynamic_threshold(shields, q, q_err=None, form: str = "eq46", **kwargs) -> Fit:
    """The dynamic threshold Θ_d: where the saturated flux extrapolates to zero (Sec. III.B).

    Parameters
    ----------
    form : {"eq46", "eq41", "eq40"}
        ``eq46``: a weighted line q_sat = A (Θ − Θ_d) (:func:`fit_saltation_flux`), the
        saltation form and the paper's plain "extrapolation to 0" of Fig. 5b; ``eq41``:
        the line q_sat/√Θ = A (Θ − Θ_d) of Fig. 5a (:func:`fit_rescaled_flux`), the
        bed-load form; ``eq40``: the bed-load model itself (:func:`fit_bed_load_flux`).
    kwargs
        Passed on (``max_shields``, ``phi_bed``, ``cd_inf``).

    Returns
    -------
    Fit
        With ``shields_threshold`` and its error.

    Notes
    -----
    The paper's values: Θ_d ≈ 0.12 at ρ_p/ρ_f = 2, ≈ 0.004 at 2000.
    """
    if form == "eq46":
        return fit_saltation_flux(shields, q, q_err, **kwargs)
    if form == "eq41":
        return fit_rescaled_flux(shields, q, q_err, 1.5, **kwargs)
    if form == "eq40":
        return fit_bed_load_flux(shields, q, q_err, **kwargs)
    raise ValueError(f"form = {form!r}: must be 'eq46' (line), 'eq41' (line of q/sqrt(Theta)) or 'eq40' "
                     "(bed-load model)")


def fit_moving_grains(shields, n, n_err=None, max_shields: float | None = None) -> Fit:
    """Θ_d and μ_d from the number of moving grains, Eq. 39: n linear in Θ − Θ_d (Fig. 12).

    Returns
    -------
    Fit
        ``shields_threshold`` and ``mu_d``; NaN with a reason for no moving grains or
        fewer than two runs with n > 0.

    Notes
    -----
    n = (Θ − Θ_d)/((π/6) μ_d d²): a weighted line n = a + b Θ gives μ_d = 6/(π b),
    Θ_d = −a/b.  The paper finds μ_d ≈ 1 in both regimes.
    """
    fit = _threshold_line("n = (Theta - Theta_d) / (pi/6 mu_d) (Eq. 39)", "n", shields, n, n_err, max_shields,
                          ("shields_threshold", "mu_d"))
    if isinstance(fit, Fit):
        return fit
    form, t, te, coef, cov, chi2, npts = fit
    mu = 6.0 / (math.pi * coef[1])
    return Fit(form, {"shields_threshold": t, "mu_d": mu},
               {"shields_threshold": te, "mu_d": mu * math.sqrt(cov[1, 1]) / coef[1]}, npts, chi2)


def fit_grain_velocity(shields, u_bar, u_err, shields_threshold: float, density_ratio: float,
                       cd_inf: float | None = None) -> Fit:
    """u_d and μ_s/μ_d from the mean grain velocity, Eq. 38: ū linear in √(Θ/Θ_d) (Fig. 13).

    Parameters
    ----------
    u_bar, u_err : array_like
        ū of Eq. 33 and its error, √(gd).
    shields_threshold : float
        Θ_d (from :func:`dynamic_threshold`); its error is not propagated.

    Returns
    -------
    Fit
        ``threshold_velocity`` u_d (√(gd)), ``intercept`` ū at Θ = 0 extrapolated,
        ``velocity_at_threshold`` ū at Θ = Θ_d (in √((s−1)gd), Fig. 13: slightly below 1),
        ``slope`` (dū/d√(Θ/Θ_d), √(gd)), ``mu_ratio`` μ_s/μ_d, and ``mu_s_eq36`` (μ_s from
        u_d by Eq. 36); ``mu_ratio`` and ``mu_s_eq36`` NaN with a reason when ū does not
        extrapolate to a negative value at Θ = 0 (Eq. 38 then has no μ_d < μ_s).

    Notes
    -----
    ū = u_d x − u_d √(μ_d/μ_s), x = √(Θ/Θ_d): a weighted line gives u_d = slope,
    μ_s/μ_d = (slope/intercept)², and μ_s = 3 C_d^∞ u_d² / (4 (s − 1)) from Eq. 36.
    In saltation ū is nearly constant (Eq. 45): the slope is then ≈ 0.
    """
    cd_inf = _solver_value("cd_inf", cd_inf)
    form = "u_bar = u_d (sqrt(Theta/Theta_d) - sqrt(mu_d/mu_s)) (Eq. 38)"
    names = ("threshold_velocity", "slope", "intercept", "velocity_at_threshold", "mu_ratio", "mu_s_eq36")
    if not (shields_threshold > 0):
        return failed_fit(form, names, 0, f"Θ_d = {shields_threshold!r}: needs a threshold > 0")
    th, uu, e = _moving(shields, u_bar, u_err, None)
    if len(uu) < 2 or np.ptp(th) == 0:
        return failed_fit(form, names, len(uu), f"{len(uu)} run(s) with moving grains at distinct Θ: the line needs 2")
    x = np.sqrt(th / shields_threshold)
    coef, cov, chi2 = weighted_line(x, uu, e)
    b, a = float(coef[1]), float(coef[0])
    scale = math.sqrt(density_ratio - 1.0)
    values = {"threshold_velocity": b, "slope": b, "intercept": a, "velocity_at_threshold": (a + b) / scale}
    errors = {"threshold_velocity": math.sqrt(cov[1, 1]), "slope": math.sqrt(cov[1, 1]),
              "intercept": math.sqrt(cov[0, 0]),
              "velocity_at_threshold": _propagate(lambda p: (p[0] + p[1]) / scale, coef, cov)}
    reason = ""
    if b > 0 and a < 0:
        values["mu_ratio"] = (b / a) ** 2
        errors["mu_ratio"] = _propagate(lambda p: (p[1] / p[0]) ** 2, coef, cov)
        values["mu_s_eq36"] = 3.0 * cd_inf * b**2 / (4.0 * (density_ratio - 1.0))
        errors["mu_s_eq36"] = 2.0 * values["mu_s_eq36"] * errors["slope"] / b
    else:
        values["mu_ratio"] = values["mu_s_eq36"] = errors["mu_ratio"] = errors["mu_s_eq36"] = math.nan
        reason = (f"ū extrapolates to {a:.3g} at Θ = 0 with slope {b:.3g}: Eq. 38 needs a slope > 0 and a "
                  "negative intercept (μ_d < μ_s), so no μ_s/μ_d")
    return Fit(form, values, errors, len(uu), chi2, reason)


def friction_coefficients(shields, n, n_err, u_bar, u_err, density_ratio: float,
                          shields_threshold: float | None = None, cd_inf: float | None = None) -> Fit:
    """μ_d (Eq. 39) and μ_s (Eq. 38) of the bed-load model from n and ū (Figs. 12-13).

    Parameters
    ----------
    shields_threshold : float, optional
        Θ_d for Eq. 38; default the one of the n fit.

    Returns
    -------
    Fit
        ``mu_d`` (from n, :func:`fit_moving_grains`), ``mu_ratio`` μ_s/μ_d and
        ``mu_s`` = μ_d × μ_s/μ_d (from ū, :func:`fit_grain_velocity`), ``mu_s_eq36`` (μ_s
        from u_d by Eq. 36), ``shields_threshold`` (the one used); the reason of either
        fit when it fails.

    Notes
    -----
    The paper: μ_d ≈ 1 in both regimes, μ_s ≈ 6 μ_d (Sec. IV.C.2).
    """
    form = "mu_d from n (Eq. 39), mu_s/mu_d from u_bar (Eq. 38)"
    nfit = fit_moving_grains(shields, n, n_err)
    th_d = nfit["shields_threshold"] if shields_threshold is None else shields_threshold
    ufit = fit_grain_velocity(shields, u_bar, u_err, th_d, density_ratio, cd_inf) \
        if np.isfinite(th_d) else failed_fit("", ("mu_ratio", "mu_s_eq36"), 0, "no threshold")
    mu_d, mu_d_e = nfit["mu_d"], nfit.error("mu_d")
    ratio, ratio_e = ufit["mu_ratio"], ufit.error("mu_ratio")
    mu_s = mu_d * ratio
    mu_s_e = abs(mu_s) * math.hypot(mu_d_e / mu_d, ratio_e / ratio) if np.isfinite(mu_s) else math.nan
    reason = "; ".join(r for r in (nfit.reason, ufit.reason) if r)
    return Fit(form, {"mu_d": mu_d, "mu_s": mu_s, "mu_ratio": ratio, "mu_s_eq36": ufit["mu_s_eq36"],
                      "shields_threshold": th_d},
               {"mu_d": mu_d_e, "mu_s": mu_s_e, "mu_ratio": ratio_e, "mu_s_eq36": ufit.error("mu_s_eq36"),
                "shields_threshold": nfit.error("shields_threshold") if shields_threshold is None else 0.0},
               min(nfit.n_points, ufit.n_points), math.nan, reason, extra={"n_fit": nfit, "u_fit": ufit})


def flux_exponent(shields, q, q_err=None, shields_threshold: float = 0.0, shields_threshold_err: float = 0.0,
                  min_ratio: float = 1.5) -> Fit:
    """Exponent β of q_sat ∝ Θ^(β−1) (Θ − Θ_d): 3/2 in water (Eq. 41), 1 in air (Eq. 46).

    Parameters
    ----------
    shields_threshold, shields_threshold_err : float
        Θ_d and its error; 0 fits a plain power law q_sat ∝ Θ^β.
    min_ratio : float
        Only runs with Θ ≥ min_ratio Θ_d enter (the asymptotic regime; near threshold
        the error of Θ_d dominates q/(Θ − Θ_d)).

    Returns
    -------
    Fit
        ``exponent`` β, its error including the error of Θ_d (the fit redone at
        Θ_d ± σ, half the change added in quadrature); NaN with a reason for fewer than
        two runs in range.

    Notes
    -----
    ln(q_sat/(Θ − Θ_d)) = c + (β − 1) ln Θ, a weighted line (:func:`power_law_fit`).
    This is the paper's Fig. 5: q_sat/√Θ linear in Θ in water, q_sat linear in Θ in air.
    """
    form = "q_sat ∝ Theta^(beta-1) (Theta - Theta_d)"
    th = np.asarray(shields, float)
    qq = np.asarray(q, float)
    e = None if q_err is None else np.asarray(q_err, float)

    def one(td):
        keep = (th >= min_ratio * td) & (th > td) & (qq > 0) & np.isfinite(qq)
        y = qq[keep] / (th[keep] - td)
        ye = None if e is None else e[keep] / (th[keep] - td)
        return power_law_fit(th[keep], y, ye)

    f = one(shields_threshold)
    if not f.ok:
        return failed_fit(form, ("exponent",), f.n_points, f"in Θ ≥ {min_ratio:g} Θ_d: {f.reason}")
    beta, err = f["exponent"] + (1.0 if shields_threshold > 0 else 0.0), f.error("exponent")
    if shields_threshold > 0 and shields_threshold_err > 0:
        lo, hi = one(shields_threshold - shields_threshold_err), one(shields_threshold + shields_threshold_err)
        if lo.ok and hi.ok:
            err = math.hypot(err, 0.5 * (hi["exponent"] - lo["exponent"]))
    return Fit(form, {"exponent": beta}, {"exponent": err}, f.n_points, f.chi2_red)


def flux_linearity(shields, q, q_err=None, exponent: float = 1.5, min_shields: float = 0.0) -> Fit:
    """Whether the rescaled flux of Fig. 5, y = q_sat/Θ^(β−1), is a line in Θ over Θ ≥ ``min_shields``.

    Parameters
    ----------
    shields, q, q_err : array_like
        Θ, q_sat and its error (d √((s−1) g d)); runs with q ≤ 0 do not enter.
    exponent : float
        β: 3/2 in bed load (Fig. 5a plots q_sat/√Θ, linear by Eq. 41), 1 in saltation
        (Eq. 46: q_sat itself linear).
    min_shields : float
        The lower end of the range (the paper's law is the large-Θ form of Eq. 40).

    Returns
    -------
    Fit
        ``slope_change``: the relative change of the slope dy/dΘ across the range, 2 c ΔΘ/b
        of the weighted quadratic y = a + b (Θ − Θ_m) + c (Θ − Θ_m)² (Θ_m the range's centre,
        ΔΘ its width): 0 for a line; ``zero``: where the weighted line through the same
        points crosses y = 0 (the threshold of Eq. 41, "Θ_d its zero") and ``amplitude``
        its slope.  NaN with a reason for fewer than 4 points (3 parameters and one degree
        of freedom).

    Notes
    -----
    A weighted polynomial (:func:`weighted_polynomial`), errors scaled by √χ²_red when the
    scatter exceeds them; the error of ``slope_change`` by the delta method.
    """
    form = f"q_sat / Theta^{exponent - 1:g} linear in Theta" + (" (Eq. 41, Fig. 5a)" if exponent == 1.5 else
                                                                 " (Eq. 46, Fig. 5b)" if exponent == 1.0 else "")
    names = ("slope_change", "zero", "amplitude")
    th, qq, e = _moving(shields, q, q_err, None)
    keep = th >= min_shields
    th, qq = th[keep], qq[keep]
    e = e[keep] if e is not None else None
    if len(np.unique(th)) < 4:
        return failed_fit(form, names, len(th), f"{len(np.unique(th))} distinct Θ ≥ {min_shields:.3g} with "
                          "transport: a test of linearity (a quadratic) needs 4")
    scale = th ** (1.0 - exponent)
    y, ye = qq * scale, None if e is None else e * scale
    centre, width = 0.5 * (th.min() + th.max()), float(np.ptp(th))
    coef, cov, chi2 = weighted_polynomial(th - centre, y, ye, 2)
    line, lcov, _ = weighted_line(th, y, ye)
    change = (lambda c: 2.0 * c[2] * width / c[1]) if coef[1] != 0 else None
    values = {"slope_change": change(coef) if change else math.nan,
              "zero": float(-line[0] / line[1]) if line[1] > 0 else math.nan, "amplitude": float(line[1])}
    errors = {"slope_change": _propagate(change, coef, cov) if change else math.nan,
              "zero": _propagate(lambda c: -c[0] / c[1], line, lcov) if line[1] > 0 else math.nan,
              "amplitude": math.sqrt(lcov[1, 1])}
    reason = "" if line[1] > 0 else f"q_sat/Θ^{exponent - 1:g} does not grow with Θ (slope {line[1]:.3g})"
    return Fit(form, values, errors, len(th), chi2, reason,
               extra={"range": (float(th.min()), float(th.max()))})


def fit_flux_law(shields, q, q_err=None) -> Fit:
    """Θ_d, β and A of q_sat = A Θ^(β−1) (Θ − Θ_d) fitted to every run that transports.

    A joint fit with a free zero: Θ_d does not depend on which runs are called "lowest",
    and β lets the curve bend (a convex q_sat pulls a line through the lowest runs to a
    zero above the true one).  β = 3/2 is Eq. 41's large-Θ form, β = 1 Eq. 46.

    Returns
    -------
    Fit
        ``shields_threshold`` Θ_d, ``exponent`` β, ``amplitude`` A; NaN with a reason for
        fewer than 4 distinct Θ with transport or a fit that does not converge.

    Notes
    -----
    scipy.optimize.curve_fit (:func:`_curve_fit`), weighted by the errors, with
    0 < Θ_d < min Θ, 0 < β < 4, A > 0.
    """
    form = "q_sat = A Theta^(beta-1) (Theta - Theta_d)"
    names = ("shields_threshold", "exponent", "amplitude")
    runs = _three_parameter_runs(form, names, "the law", shields, q, q_err, None)
    if isinstance(runs, Fit):
        return runs
    th, qq, e = runs

    def model(x, t, beta, a):
        return a * x ** (beta - 1.0) * (x - t)

    lin = fit_saltation_flux(th, qq, e)
    t0 = lin["shields_threshold"] if lin.ok and 0 < lin["shields_threshold"] < th.min() else 0.5 * th.min()
    a0 = max(float(np.sum(qq * (th - t0)) / np.sum((th - t0) ** 2)), 1e-9)
    try:
        p, cov, chi2 = _curve_fit(model, th, qq, e, [t0, 1.0, a0], ([0.0, 0.0, 0.0], [th.min(), 4.0, np.inf]))
    except (RuntimeError, ValueError) as exc:
        return failed_fit(form, names, len(qq), f"the flux law did not converge: {exc}")
    values = {"shields_threshold": float(p[0]), "exponent": float(p[1]), "amplitude": float(p[2])}
    errors = {k: math.sqrt(cov[i, i]) for i, k in enumerate(names)}
    return Fit(form, values, errors, len(qq), chi2)


def transport_layer_scaling(density_ratio, lam, lam_err=None, min_density_ratio: float = 100.0) -> Fit:
    """λ ∝ (ρ_p/ρ_f)^β d at large density ratio (Fig. 8; the paper: β = 1, the drag length).

    Returns
    -------
    Fit
        ``exponent`` β and ``prefactor`` (λ = prefactor × s^β d) over s ≥ ``min_density_ratio``,
        NaN with the reason with fewer than 3 density ratios there (two points give a line
        without an error bar); ``drag_length_ratio`` the mean of λ/(s d) there.

    Notes
    -----
    A log-log line (:func:`power_law_fit`); λ of Eq. 30.
    """
    s, lam = np.asarray(density_ratio, float), np.asarray(lam, float)
    keep = s >= min_density_ratio
    e = None if lam_err is None else np.asarray(lam_err, float)[keep]
    f = power_law_fit(s[keep], lam[keep], e)
    ratio = lam[keep] / s[keep]
    ok = np.isfinite(ratio)
    values = dict(f.values, drag_length_ratio=float(ratio[ok].mean()) if ok.any() else math.nan)
    errors = dict(f.errors, drag_length_ratio=float(ratio[ok].std(ddof=1) / math.sqrt(ok.sum()))
                  if ok.sum() > 1 else math.nan)
    reason = f"over s >= {min_density_ratio:g}: {f.reason}" if f.reason else ""
    if not reason and f.n_points < 3:   # a line through two points fits them exactly: no error bar
        reason = (f"over s >= {min_density_ratio:g}: {f.n_points} density ratios (s = "
                  f"{', '.join(f'{v:g}' for v in s[keep][np.isfinite(lam[keep])])}); the line through them, "
                  f"beta = {f['exponent']:.3g}, has no error bar: a fit needs 3")
        values = dict(values, exponent=math.nan, prefactor=math.nan)
        errors = dict(errors, exponent=math.nan, prefactor=math.nan)
    return Fit("lambda = C s^beta d (Eq. 30, Fig. 8)", values, errors, f.n_points, f.chi2_red, reason)


# ---- roughness and the focal point (Figs. 2, 10, 11) ---------------------------

def log_layer_fit(z, u, ustar: float, zmin: float, zmax: float, kappa: float | None = None) -> Fit:
    """z0 of the log law u = (u_*/κ) ln(z/z0) over [zmin, zmax], checking that it is one.

    Returns
    -------
    Fit
        ``z0`` (d, :func:`roughness_length`: κ imposed) and ``kappa_fit`` (the slope
        of u against ln z, as 1/κ_fit in units of u_*); NaN with a reason for fewer than
        three heights in range, u_* ≤ 0, or no log region (κ_fit more than
        :data:`LOG_SLOPE_TOLERANCE` away from κ).

    Notes
    -----
    z0 = exp⟨ln z − κ u / u_*⟩ over the range (Sec. II.D, Fig. 2).
    """
    kappa = _solver_value("kappa", kappa)
    form = "u = (u_*/kappa) ln(z/z0)"
    z, u = np.asarray(z, float), np.asarray(u, float)
    m = (z >= zmin) & (z <= zmax) & (z > 0) & np.isfinite(u)
    names = ("z0", "kappa_fit")
    if not ustar > 0:
        return failed_fit(form, names, 0, f"u_* = {ustar!r}: no log law in a still fluid")
    if m.sum() < 3:
        return failed_fit(form, names, int(m.sum()), f"{int(m.sum())} height(s) in [{zmin:g}, {zmax:g}]: need 3")
    slope = np.polyfit(np.log(z[m]), u[m], 1)[0]
    kfit = ustar / slope if slope > 0 else math.nan
    z0 = roughness_length(z, u, ustar, zmin, zmax, kappa)
    if not (abs(kfit / kappa - 1.0) <= LOG_SLOPE_TOLERANCE):
        return Fit(form, {"z0": math.nan, "kappa_fit": kfit}, {"z0": math.nan, "kappa_fit": math.nan}, int(m.sum()),
                   reason=f"no log region in [{zmin:g}, {zmax:g}] d: u grows as (u_*/{kfit:.3g}) ln z, "
                          f"not (u_*/{kappa:g}) ln z")
    resid = np.log(z[m]) - kappa * u[m] / ustar
    return Fit(form, {"z0": z0, "kappa_fit": kfit},
               {"z0": z0 * float(resid.std(ddof=1)) / math.sqrt(m.sum()), "kappa_fit": math.nan}, int(m.sum()))


def profile_roughness(z, u, tau_p, ustar: float, rho_f: float, kappa: float | None = None,
                      nu: float | None = None) -> Fit:
    """z0 of a run's time-averaged profile over the log region above the grains (Figs. 2, 11).

    The range is that of :func:`log_layer_roughness` (where the grains carry less than
    :data:`CLEAR_FRACTION` of the stress, at least :data:`LOG_MIN_START` d up, one
    decade), starting no lower than :data:`LOG_MIN_WALL_UNITS` ν/u_* when the viscosity
    ``nu`` is given; the fit is :func:`log_layer_fit`, which says when there is no log
    region (e.g. a column that ends in the buffer layer).  ``tau_p`` in the units of
    ρ_f u_*².
    """
    z, u, tau_p = (np.asarray(a, float) for a in (z, u, tau_p))
    T = rho_f * ustar**2
    if not T > 0:
        return failed_fit("u = (u_*/kappa) ln(z/z0)", ("z0", "kappa_fit"), 0, "still fluid: no log law")
    clear = np.nonzero((tau_p <= CLEAR_FRACTION * T) & (z > CLEAR_MIN_HEIGHT))[0]
    if len(clear) == 0:
        return failed_fit("u = (u_*/kappa) ln(z/z0)", ("z0", "kappa_fit"), 0,
                       "the grains carry stress up to the top of the column: no height clear of them")
    start = max(z[clear[0]], LOG_MIN_START, 0.0 if nu is None else LOG_MIN_WALL_UNITS * nu / ustar)
    return log_layer_fit(z, u, ustar, start, min(LOG_DECADE * start, z[-1]), kappa)


def focal_point(ustar, z0, z0_err=None, kappa: float | None = None) -> Fit:
    """The focal point (U_f, H_f) of Eq. 47 from the roughness z0 against u_* (Fig. 11).

    Parameters
    ----------
    ustar : array_like
        u_* of each run (√(gd); Eq. 27: u_* = √(Θ (s − 1))).
    z0, z0_err : array_like
        Roughness of each run (d) and its error.

    Returns
    -------
    Fit
        ``velocity`` U_f (√(gd)) and ``height`` H_f (d); NaN with the reason "no focal
        point" when z0 does not grow with u_* by more than :data:`FOCAL_SIGNIFICANCE`
        standard errors, or ln z0 does not follow Eq. 47 (R² < :data:`FOCAL_MIN_R2`):
        the bed-load regime (Fig. 10a), where the grains barely disturb the flow.

    Notes
    -----
    z0 = H_f exp(−κ U_f/u_*): a weighted line ln z0 = ln H_f − κ U_f (1/u_*).
    """
    kappa = _solver_value("kappa", kappa)
    form = "z0 = H_f exp(-kappa U_f / u_*) (Eq. 47)"
    names = ("velocity", "height")
    cols = [ustar, z0] + ([] if z0_err is None else [z0_err])
    (us, zz, *e), _ = _clean(*cols, positive=1)
    keep = us > 0
    us, zz = us[keep], zz[keep]
    e = _errors_or_none(e[0][keep], len(zz)) if e else None
    if len(zz) < 3 or len(np.unique(us)) < 3:
        return failed_fit(form, names, len(zz), f"{len(zz)} run(s) with z0 > 0: Eq. 47 has two parameters, and a "
                       "test of it needs 3")
    x, y = 1.0 / us, np.log(zz)
    coef, cov, chi2 = weighted_line(x, y, None if e is None else e / zz)
    U, Ue = -coef[1] / kappa, math.sqrt(cov[1, 1]) / kappa
    H, He = math.exp(coef[0]), math.exp(coef[0]) * math.sqrt(cov[0, 0])
    r2 = 1.0 - float(np.sum((y - coef[0] - coef[1] * x) ** 2)) / float(np.sum((y - y.mean()) ** 2)) \
        if np.ptp(y) > 0 else 0.0
    reason = ""
    if not U > FOCAL_SIGNIFICANCE * Ue:
        reason = (f"no focal point: z0 does not grow with u_* (U_f = {U:.3g} ± {Ue:.2g} √(gd), less than "
                  f"{FOCAL_SIGNIFICANCE:g} σ above 0)")
    elif r2 < FOCAL_MIN_R2:
        reason = f"no focal point: ln z0 does not follow Eq. 47 in 1/u_* (R² = {r2:.2f} < {FOCAL_MIN_R2:g})"
    if reason:
        return Fit(form, {k: math.nan for k in names}, {k: math.nan for k in names}, len(zz), chi2, reason,
                   extra={"velocity_fit": U, "height_fit": H, "r2": r2})
    return Fit(form, {"velocity": U, "height": H}, {"velocity": Ue, "height": He}, len(zz), chi2,
               extra={"r2": r2})


def profile_crossing(z, u_profiles, ustar, zmin: float = 0.5, zmax: float | None = None) -> Fit:
    """Where velocity profiles at different u_* cross: the focal point read off Fig. 10b.

    Parameters
    ----------
    z : array (nz,)
        Common heights (d).
    u_profiles : array (nprofiles, nz)
        u(z) of each run (√(gd)).
    ustar : array (nprofiles,)
        u_* of each run.
    zmin, zmax : float
        The heights searched (default up to the top).

    Returns
    -------
    Fit
        ``height`` (d) where the relative spread of u across the profiles (standard
        deviation over mean) is smallest in [zmin, zmax], and ``velocity`` (their mean u
        there); NaN with the reason "profiles do not cross" when that spread is not below
        :data:`CROSSING_MAX_SPREAD` of the relative spread of u_*, or with fewer than 3
        profiles (two profiles always cross somewhere).  ``extra["spread"]`` is that ratio.

    Notes
    -----
    Eq. 47 assumes u(H_f) = U_f for every u_*: the relative spread vanishes there.
    Profiles that scale with u_* (an undisturbed flow, the bed-load assumption of Eq. 38)
    have the relative spread of u_* at every height and no crossing.
    """
    form = "u(H_f) = U_f for every u_* (Eq. 47)"
    names = ("height", "velocity")
    z = np.asarray(z, float)
    U = np.atleast_2d(np.asarray(u_profiles, float))
    us = np.atleast_1d(np.asarray(ustar, float))
    if U.shape[0] != len(us):
        raise ValueError(f"{U.shape[0]} profiles but {len(us)} shear velocities")
    if U.shape[0] < 3 or np.ptp(us) == 0:
        return failed_fit(form, names, U.shape[0], f"{U.shape[0]} profile(s) at distinct u_*: two always cross "
                          "somewhere, a focal point needs 3")
    zmax = z[-1] if zmax is None else zmax
    mean = U.mean(axis=0)
    m = (z >= zmin) & (z <= zmax) & (mean > 0) & np.all(np.isfinite(U), axis=0)
    if m.sum() < 2:
        return failed_fit(form, names, U.shape[0], f"no heights with u > 0 in [{zmin:.3g}, {zmax:.3g}] d")
    rel = U[:, m].std(axis=0) / mean[m] / (us.std() / us.mean())
    i = int(np.argmin(rel))
    H, V = float(z[m][i]), float(mean[m][i])
    if not rel[i] < CROSSING_MAX_SPREAD:
        return Fit(form, {"height": math.nan, "velocity": math.nan}, {"height": math.nan, "velocity": math.nan},
                   U.shape[0], reason=f"profiles do not cross: in [{zmin:.3g}, {zmax:.3g}] d the relative spread of u "
                                      f"is at least {rel[i]:.2f} of that of u_* (at z = {H:.3g} d), not below "
                                      f"{CROSSING_MAX_SPREAD:g}", extra={"spread": float(rel[i]), "height_min": H})
    return Fit(form, {"height": H, "velocity": V}, {"height": math.nan, "velocity": float(U[:, m][:, i].std())},
               U.shape[0], extra={"spread": float(rel[i])})


# ---- profiles at several √(Θ/Θ_d) (Figs. 7, 9, 10) ------------------------------

def shear_velocity_ratio(shields, shields_threshold: float):
    """u_*/u_*d = √(Θ/Θ_d), the abscissa of Figs. 7, 9, 10, 13, 14."""
    return np.sqrt(np.asarray(shields, float) / shields_threshold)


def select_by_ratio(shields, shields_threshold: float, ratios) -> list[int]:
    """Indices of the runs whose √(Θ/Θ_d) is nearest each of ``ratios`` (each run once,
    NaN Θ skipped), in the order of ``ratios``; a ratio whose nearest run is taken
    already is dropped."""
    x = shear_velocity_ratio(shields, shields_threshold)
    chosen = []
    for r in ratios:
        d = np.abs(x - r)
        d[~np.isfinite(d)] = np.inf
        if np.isfinite(d).any():
            i = int(np.argmin(d))
            if i not in chosen:
                chosen.append(i)
    return chosen


def stress_over_threshold(tau_f, shields_threshold: float):
    """τ^f(z)/τ_d of Fig. 9, τ_d = Θ_d (ρ_p − ρ_f) g d; ``tau_f`` in (ρ_p − ρ_f) g d (as in result.h5)."""
    return np.asarray(tau_f, float) / shields_threshold


def velocity_over_threshold(u, density_ratio: float, shields_threshold: float):
    """u(z)/u_*d with the threshold shear velocity u_*d = √(Θ_d (s − 1)) √(gd) (Eq. 27),
    for Fig. 10; ``u`` in √(gd)."""
    return np.asarray(u, float) / math.sqrt(shields_threshold * (density_ratio - 1.0))


def velocity_at_max_transport(z_grains, flux_density, z, u) -> tuple[float, float]:
    """(height of the maximum of ϑ, u there): the inset of Fig. 10 ("z ≈ 1 d"); NaN without flux."""
    zg, f = np.asarray(z_grains, float), np.asarray(flux_density, float)
    if not np.any(f > 0):
        return math.nan, math.nan
    zm = float(zg[int(np.nanargmax(f))])
    return zm, float(np.interp(zm, np.asarray(z, float), np.asarray(u, float)))


def threshold_height(z, tau_f, shields_threshold: float) -> float:
    """Lowest height above which τ^f ≥ τ_d everywhere (Fig. 9: ≈ 0 in bed load, ≈ 10 d in
    saltation).  NaN when τ^f never reaches τ_d (Θ < Θ_d)."""
    z, r = np.asarray(z, float), stress_over_threshold(tau_f, shields_threshold)
    below = np.nonzero(r < 1.0)[0]
    if len(below) == 0:
        return float(z[0])
    i = below[-1]
    if i == len(z) - 1:
        return math.nan
    return float(np.interp(1.0, [r[i], r[i + 1]], [z[i], z[i + 1]]))


# ---- exchange time (Eqs. 53-54, Fig. 14) -----------------------------------------

def exchange_decay_averaged(t, u_snapshots, area: float, threshold: float = 0.5, max_lag: float | None = None):
    """n_t of Eq. 53 averaged over every snapshot taken as the time origin.

    Parameters
    ----------
    t : array (ns,)
        Snapshot times, equally spaced.
    u_snapshots : array (ns, N)
        Horizontal velocity of every grain (√(gd)), same grain order in every row.
    threshold : float
        The ensemble E is the grains with u > threshold at the origin (paper: 1/2).
    max_lag : float, optional
        Longest lag (default: half the record, so that every lag has as many origins
        as it can).

    Returns
    -------
    lag, n_t, n_t_err, ensemble : ndarray
        Lags, the mean n_t over origins, its standard error over origins (origins
        closer than T_ex are correlated: a lower bound), and the mean size of E.

    Notes
    -----
    n_t = (Σ_{p∈E} u_p)² / (A Σ_{p∈E} u_p²) (Eq. 53), one E per origin.
    """
    t = np.asarray(t, float)
    u = np.asarray(u_snapshots, float)
    ns = len(t)
    if u.ndim != 2 or u.shape[0] != ns:
        raise ValueError(f"u_snapshots has shape {u.shape}: needs one row per snapshot time ({ns})")
    if ns < 2:
        return np.zeros(ns), np.zeros(ns), np.full(ns, math.nan), np.zeros(ns)
    dt = float(np.median(np.diff(t)))
    lags = int(round((0.5 * (t[-1] - t[0]) if max_lag is None else max_lag) / dt))
    lags = max(1, min(lags, ns - 1))
    rows, sizes = [], []
    for o in range(ns - lags):
        ens = u[o] > threshold
        sizes.append(ens.sum())
        s1 = u[o:o + lags + 1, ens].sum(axis=1)
        s2 = (u[o:o + lags + 1, ens] ** 2).sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            rows.append(np.where(s2 > 0, s1**2 / (area * s2), 0.0))
    rows = np.array(rows)
    err = rows.std(axis=0, ddof=1) / math.sqrt(len(rows)) if len(rows) > 1 else np.full(lags + 1, math.nan)
    return np.arange(lags + 1) * dt, rows.mean(axis=0), err, np.full(lags + 1, float(np.mean(sizes)))


def exchange_fit(t, n_t, n_t_err=None) -> Fit:
    """T_ex, n_0 and n_∞ of Eq. 54 fitted to a decay n_t(t).

    Returns
    -------
    Fit
        ``exchange_time`` T_ex (√(d/g)), ``n0``, ``n_inf`` (1/d²) and ``ratio`` n_∞/n_0
        (Fig. 14b); NaN with a reason for an empty ensemble (n_t(0) = 0), fewer than 4
        points, or a fit that does not converge; T_ex kept but flagged when it exceeds
        the record (the decay is not resolved).

    Notes
    -----
    n_t(t) = (n_0 − n_∞) exp(−t/T_ex) + n_∞ (Eq. 54), scipy.optimize.curve_fit with
    T_ex > 0 and n_∞ ≥ 0.  The paper: T_ex ≈ 70 √(d/g), n_∞/n_0 weakly dependent on Θ.
    """
    form = "n_t = (n0 - n_inf) exp(-t/T_ex) + n_inf (Eq. 54)"
    names = ("exchange_time", "n0", "n_inf", "ratio")
    cols = [t, n_t] + ([] if n_t_err is None else [n_t_err])
    (tt, nn, *e), _ = _clean(*cols)
    e = _errors_or_none(e[0], len(nn)) if e else None
    if len(nn) == 0 or not nn[0] > 0:
        return failed_fit(form, names, len(nn), "no grain moving at t = 0: the ensemble of Eq. 53 is empty")
    if len(nn) < 4:
        return failed_fit(form, names, len(nn), f"{len(nn)} point(s): Eq. 54 has three parameters and needs 4")
    span = float(tt[-1] - tt[0])

    def model(x, n0, ninf, T):
        return (n0 - ninf) * np.exp(-(x - tt[0]) / T) + ninf

    try:
        p, cov, chi2 = _curve_fit(model, tt, nn, e, [nn[0], max(nn[-1], 0.0), max(span / 3, 1e-9)],
                                  ([0, 0, 1e-9 * max(span, 1)], [np.inf, np.inf, np.inf]))
    except (RuntimeError, ValueError) as exc:
        return failed_fit(form, names, len(nn), f"Eq. 54 fit did not converge: {exc}")
    values = {"n0": float(p[0]), "n_inf": float(p[1]), "exchange_time": float(p[2]),
              "ratio": float(p[1] / p[0]) if p[0] > 0 else math.nan}
    errors = {"n0": math.sqrt(cov[0, 0]), "n_inf": math.sqrt(cov[1, 1]), "exchange_time": math.sqrt(cov[2, 2]),
              "ratio": _propagate(lambda v: v[1] / v[0], p, cov) if p[0] > 0 else math.nan}
    reason = ""
    if p[2] > span:
        reason = f"the decay is not resolved: T_ex = {p[2]:.3g} exceeds the record of {span:.3g} √(d/g)"
    return Fit(form, values, errors, len(nn), chi2, reason)


def exchange_time(t, u_snapshots, area: float, threshold: float = 0.5, max_lag: float | None = None) -> Fit:
    """The exchange time of a run from its snapshots: :func:`exchange_decay_averaged`
    then :func:`exchange_decay_fit` (Eqs. 53-54, Fig. 14).

    Returns
    -------
    Fit
        As :func:`exchange_decay_fit`.
    """
    lag, nt, err, size = exchange_decay_averaged(t, u_snapshots, area, threshold, max_lag)
    record = float(np.ptp(np.asarray(t, float))) if len(t) else 0.0
    return exchange_decay_fit(lag, nt, err, size, record, threshold)


def exchange_decay_fit(lag, n_t, n_t_err, ensemble, record: float, threshold: float = 0.5) -> Fit:
    """The exchange time of a run from its averaged decay (:func:`exchange_decay_averaged`
    over a record of ``record`` √(d/g)): :func:`exchange_fit` (Eq. 54, Fig. 14).  The
    decay is what an archived result keeps of its snapshots (:mod:`sedtrans.archive`).

    Returns
    -------
    Fit
        As :func:`exchange_fit`, with ``extra`` holding the decay (``lag``, ``n_t``,
        ``n_t_err``, ``ensemble``) and the ``record`` length; NaN with a reason when the
        ensemble holds fewer than :data:`MIN_ENSEMBLE` grains on average (``threshold``,
        √(gd), named in it); the values kept but flagged "too short" when the record is
        shorter than :data:`EXCHANGE_MIN_RECORD` decay times.
    """
    lag, nt, err, size = (np.asarray(a, float) for a in (lag, n_t, n_t_err, ensemble))
    decay = {"lag": lag, "n_t": nt, "n_t_err": err, "ensemble": size}
    mean_size = float(size[0]) if len(size) else 0.0
    if mean_size < MIN_ENSEMBLE:
        f = failed_fit("n_t = (n0 - n_inf) exp(-t/T_ex) + n_inf (Eq. 54)", ("exchange_time", "n0", "n_inf", "ratio"),
                    len(lag), f"{mean_size:.3g} grain(s) above u = {threshold:g} √(gd) on average: fewer than "
                              f"{MIN_ENSEMBLE} make no decay to fit")
    else:
        f = exchange_fit(lag, nt, err if np.all(np.isfinite(err)) and np.all(err > 0) else None)
    record = float(record)
    decay["record"] = record
    reason = f.reason
    if f.ok and record < EXCHANGE_MIN_RECORD * f["exchange_time"]:
        reason = (f"too short: the record of {record:.3g} sqrt(d/g) is {record / f['exchange_time']:.1f} decay times "
                  f"(T_ex = {f['exchange_time']:.3g} fitted); a measurement needs {EXCHANGE_MIN_RECORD:g}")
    return Fit(f.form, f.values, f.errors, f.n_points, f.chi2_red, reason, extra=decay)
