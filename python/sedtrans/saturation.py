"""The saturation time, measured: the flux's relaxation after a step in Θ (Sec. V, issue 29).

The paper derives the saturation time of bed load from a model (Eqs. 50-51: "on the order
of few √(d/g)") and contrasts it with the exchange time it measures (T_ex ≈ 70 √(d/g),
Fig. 14c), but never measures T_sat itself.  Here a run is driven by a schedule of sudden
steps of the Shields number (:mod:`sedtrans.forcing`, e.g. a square wave as a ``table``),
the flux record around each step is cut out (:func:`step_segments`), the segments of like
steps (several steps of a run, several beds) are averaged, and

    q(t) = q_∞ + (q_0 − q_∞) exp(−(t − t_0 − δ)/T_sat)   for t ≥ t_0 + δ,   q_0 before,

is fitted to the mean (:func:`fit_relaxation`), with its error from the spread between the
repetitions (a jackknife over them).  Beside it, the model's value: Eq. 51 with the
measured friction coefficients and threshold velocity (:func:`model_saturation_time`), and
Eq. 50 linearised with the drag law of Eq. 4 instead of C_d^∞ alone
(:func:`drag_law_saturation_time`), and the fluid's own spin-up time when the column has
its inertia (:func:`spin_up_time`).  Pure functions: arrays in, numbers out; code units
(times in √(d/g), q in d √((s−1) g d) as q_sat of Eq. 29).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import curve_fit

from . import column, forcing
from .analysis import Fit, failed_fit

__all__ = ["FORM", "MIN_REPETITIONS", "MAX_RELATIVE_ERROR", "MIN_WINDOW_TIMES", "relaxation", "square_wave",
           "schedule_steps", "step_segments", "fit_relaxation", "model_saturation_time", "slip_velocity",
           "drag_law_saturation_time", "spin_up_time"]

FORM = "q = q_inf + (q_0 - q_inf) exp(-(t - t_0 - delay)/T_sat), q_0 before t_0 + delay"
#: A jackknife over fewer repetitions than this has no spread worth the name.
MIN_REPETITIONS = 3
#: A fitted T_sat whose error exceeds this fraction of it is reported, flagged "poorly
#: constrained" (the reason), rather than quoted as a measurement.
MAX_RELATIVE_ERROR = 0.5
#: The window after the step must span at least this many fitted T_sat, else q_∞ is
#: extrapolated rather than seen (flagged: "not relaxed within the window").
MIN_WINDOW_TIMES = 3.0


def relaxation(lag, q_0: float, q_inf: float, t_sat: float, delay: float = 0.0):
    """The relaxation of the flux after a step at lag 0: ``q_0`` until ``delay``, then
    q_∞ + (q_0 − q_∞) exp(−(lag − delay)/T_sat).  ``lag`` in √(d/g), t − t_0."""
    x = np.clip(np.asarray(lag, float) - delay, 0.0, None)
    return q_inf + (q_0 - q_inf) * np.exp(-x / t_sat)


def square_wave(low: float, high: float, half_period: float, cycles: int, start: float = 0.0) -> str:
    """The forcing string (``table``, :mod:`sedtrans.forcing`) of a square wave in Θ: ``high``
    until ``start``, then ``cycles`` times (``low`` for ``half_period``, ``high`` for
    ``half_period``), each change a jump (two points at one time).

    Examples
    --------
    >>> square_wave(0.2, 0.4, 30.0, 1, start=40.0)
    'table 40 0.4 40 0.2 70 0.2 70 0.4'
    """
    if not (half_period > 0 and cycles >= 1 and low >= 0 and high >= 0):
        raise ValueError(f"square_wave: half_period = {half_period!r} must be > 0, cycles = {cycles!r} >= 1, "
                         f"low = {low!r} and high = {high!r} >= 0")
    words, t = ["table"], float(start)
    for _ in range(int(cycles)):
        for before, after in ((high, low), (low, high)):
            words += [f"{t:g}", f"{before:g}", f"{t:g}", f"{after:g}"]
            t += half_period
    return " ".join(words)


def schedule_steps(spec: str, shields: float) -> list[tuple[float, float, float]]:
    """The sudden steps of a forcing string: ``(t, Θ before, Θ after)`` for each jump of a
    ``table`` (two points at one time) or a ``step``; none for the other kinds (a ramp or a
    periodic forcing has no jump)."""
    kind, values = forcing.parse(spec, shields)
    if kind != "table":
        return []
    pts = list(zip(values[0::2], values[1::2]))
    return [(t1, th0, th1) for (t0, th0), (t1, th1) in zip(pts, pts[1:]) if t1 == t0 and th1 != th0]


def step_segments(t, q, step_times, before: float, after: float):
    """The flux around each step, on one grid of lags: what :func:`fit_relaxation` averages.

    Parameters
    ----------
    t, q : array
        A run's time series (√(d/g); q_sat's unit, Eq. 29), t increasing, evenly spaced.
    step_times : sequence of float
        The steps' times t_0.
    before, after : float
        The window [t_0 − before, t_0 + after] cut around each step.

    Returns
    -------
    lag : ndarray (m,)
        t − t_0 on the record's own spacing (the first record at or after each t_0 − before).
    segments : ndarray (k, m)
        One row per step whose window lies inside the record (the others are dropped).
    kept : list of float
        The step times of those rows.

    Notes
    -----
    The grid is the record's: a step between two records is placed at the nearest record,
    so lags carry an error of at most half the spacing (0.09 √(d/g) at the default records,
    one fluid solve); no interpolation mixes two records.
    """
    t, q = np.asarray(t, float), np.asarray(q, float)
    if len(t) < 2:
        return np.empty(0), np.empty((0, 0)), []
    dt = float(np.median(np.diff(t)))
    m0, m1 = int(math.ceil(before / dt - 1e-9)), int(math.floor(after / dt + 1e-9))
    lag = np.arange(-m0, m1 + 1) * dt
    rows, kept = [], []
    for ts in step_times:
        i = int(np.argmin(np.abs(t - ts)))
        if i - m0 >= 0 and i + m1 < len(t):
            rows.append(q[i - m0:i + m1 + 1])
            kept.append(float(ts))
    return lag, (np.array(rows) if rows else np.empty((0, len(lag)))), kept


def _fit_mean(lag, mean, with_delay: bool, p0=None):
    """Least squares of :func:`relaxation` to one mean curve; returns the parameters
    (q_0, q_∞, T_sat[, δ])."""
    span = float(lag[-1])
    dt = float(np.median(np.diff(lag)))
    if p0 is None:
        pre, post = mean[lag < 0], mean[lag >= 0]
        q0 = float(np.mean(pre)) if len(pre) else float(post[0])
        qinf = float(np.mean(post[-max(1, len(post) // 5):]))
        # the first lag at which q has gone 1 - 1/e of the way: the guess for T_sat
        frac = (post - q0) / (qinf - q0) if qinf != q0 else np.ones_like(post)
        reached = np.nonzero(frac >= 1 - math.exp(-1))[0]
        tau = float(lag[lag >= 0][reached[0]]) if len(reached) else span / 3
        p0 = [q0, qinf, min(max(tau, dt), span)] + ([0.0] if with_delay else [])
    lo = [-np.inf, -np.inf, 1e-3 * dt] + ([0.0] if with_delay else [])
    hi = [np.inf, np.inf, 100.0 * span] + ([0.5 * span] if with_delay else [])
    p0 = np.clip(np.asarray(p0, float), lo, hi)

    def model(x, *p):
        return relaxation(x, *p)

    p, _ = curve_fit(model, lag, mean, p0=p0, bounds=(lo, hi), maxfev=20000)
    return p


def fit_relaxation(lag, segments, with_delay: bool = False) -> Fit:
    """T_sat, q_0 and q_∞ of the flux's relaxation after a step, from repeated steps.

    Parameters
    ----------
    lag : array (m,)
        t − t_0 (√(d/g)), negative before the step: :func:`step_segments`.
    segments : array (k, m)
        The flux after each of k like steps (all up, or all down), one row each.
    with_delay : bool
        Fit a delay δ ≥ 0 before the relaxation starts (default: δ = 0, the step at t_0).

    Returns
    -------
    Fit
        ``t_sat`` (√(d/g)), ``q_0``, ``q_inf`` (and ``delay``) fitted to the mean of the
        rows, with their jackknife errors over the rows; ``n_points`` and
        ``extra["repetitions"]`` are k; ``extra`` also holds the mean curve
        (``lag``, ``mean``, ``mean_err``: the standard error of the mean over the rows).
        NaN with a reason for fewer than :data:`MIN_REPETITIONS` rows, a flat mean (no step
        to relax from) or a fit that fails; values kept but flagged (the reason) when T_sat
        is below the record spacing (not resolved: its jackknife error then means nothing),
        when q_∞ − q_0 is within 2σ of 0 (no step resolved), when T_sat is poorly
        constrained (error above :data:`MAX_RELATIVE_ERROR` of it) or not relaxed within the
        window (shorter than :data:`MIN_WINDOW_TIMES` T_sat).

    Notes
    -----
    The model is an unweighted least-squares fit of :func:`relaxation` to the mean over the
    repetitions.  The flux record's successive points are strongly correlated (over the
    grains' own relaxation and, in a small box, the bed's intermittency), so the fit's own
    covariance, which treats the residuals as independent, would understate the error.
    The error is instead the spread between repetitions: the jackknife over the rows,
    σ² = (k − 1)/k Σ_i (θ_(i) − θ̄)², θ_(i) the fit to the mean without row i (Efron & Stein
    1981; Quenouille 1956).  It treats the repetitions as independent, which they are when
    the steps are separate beds or when each step starts from a state that has relaxed
    (windows a few T_sat long).  ``chi2_red`` is NaN (no weights).

    Examples
    --------
    >>> lag = np.arange(-20, 200) * 0.2
    >>> rows = np.array([relaxation(lag, 0.1, 0.5, 3.0) + 0.01 * k for k in range(-2, 3)])
    >>> round(fit_relaxation(lag, rows)["t_sat"], 6)
    3.0
    """
    names = ("t_sat", "q_0", "q_inf") + (("delay",) if with_delay else ())
    lag = np.asarray(lag, float)
    seg = np.atleast_2d(np.asarray(segments, float))
    k = seg.shape[0] if seg.size else 0
    if k and seg.shape[1] != len(lag):
        raise ValueError(f"fit_relaxation: segments have {seg.shape[1]} lags, lag has {len(lag)}")
    if k < MIN_REPETITIONS:
        return failed_fit(FORM, names, k, f"{k} repetition(s): the error from their spread needs {MIN_REPETITIONS}")
    if not np.all(np.isfinite(seg)):
        return failed_fit(FORM, names, k, "a segment holds a non-finite flux")
    if np.count_nonzero(lag >= 0) < 4:
        return failed_fit(FORM, names, k, "fewer than 4 records after the step")
    mean = seg.mean(axis=0)
    extra = {"repetitions": k, "lag": lag, "mean": mean, "mean_err": seg.std(axis=0, ddof=1) / math.sqrt(k),
             "error": "jackknife over repetitions"}
    if np.ptp(mean) == 0.0:
        return failed_fit(FORM, names, k, "the mean flux is flat: no step to relax from")

    def as_values(p):
        return {"t_sat": p[2], "q_0": p[0], "q_inf": p[1], **({"delay": p[3]} if with_delay else {})}

    try:
        p = _fit_mean(lag, mean, with_delay)
        jack = np.array([_fit_mean(lag, (mean * k - seg[i]) / (k - 1), with_delay, p0=p) for i in range(k)])
    except (RuntimeError, ValueError) as exc:
        f = failed_fit(FORM, names, k, f"the fit did not converge: {exc}")
        return Fit(f.form, f.values, f.errors, k, math.nan, f.reason, extra=extra)
    err = np.sqrt((k - 1) / k * np.sum((jack - jack.mean(axis=0)) ** 2, axis=0))
    values = {n: float(v) for n, v in as_values(p).items()}
    errors = {n: float(v) for n, v in as_values(err).items()}
    reasons = []
    spacing = float(np.median(np.diff(lag)))
    if values["t_sat"] < spacing:
        reasons.append(f"not resolved: T_sat = {values['t_sat']:.3g} is below the record spacing {spacing:.3g} "
                       "sqrt(d/g) (a jump, or no relaxation in the noise)")
    step, step_err = values["q_inf"] - values["q_0"], math.hypot(errors["q_inf"], errors["q_0"])
    if abs(step) < 2.0 * step_err:
        reasons.append(f"no step resolved: q_inf - q_0 = {step:.3g} ± {step_err:.2g}")
    if errors["t_sat"] > MAX_RELATIVE_ERROR * values["t_sat"]:
        reasons.append(f"poorly constrained: T_sat = {values['t_sat']:.3g} ± {errors['t_sat']:.2g} "
                       f"(error above {MAX_RELATIVE_ERROR:.0%} of it)")
    if lag[-1] < MIN_WINDOW_TIMES * values["t_sat"] + values.get("delay", 0.0):
        reasons.append(f"not relaxed within the window: {lag[-1]:.3g} sqrt(d/g) after the step is under "
                       f"{MIN_WINDOW_TIMES:g} T_sat")
    extra["jackknife"] = jack
    return Fit(FORM + " (jackknife over repetitions)", values, errors, k, math.nan, "; ".join(reasons), extra=extra)


def model_saturation_time(mu_ratio: float, threshold_velocity: float, density_ratio: float,
                          cd_inf: float | None = None, mu_ratio_err: float = 0.0,
                          threshold_velocity_err: float = 0.0) -> tuple[float, float]:
    """The bed-load model's saturation time, Eq. 51, with measured μ_s/μ_d and u_d; √(d/g).

    Parameters
    ----------
    mu_ratio : float
        μ_s/μ_d (e.g. from ū, Eq. 38: :func:`sedtrans.analysis.fit_grain_velocity`).
    threshold_velocity : float
        u_d in √(gd) (the slope of ū against √(Θ/Θ_d), Eq. 38, or Eq. 36).
    density_ratio : float
        s = ρ_p/ρ_f.
    cd_inf : float or None
        C_d^∞ of Eq. 4 (None: the solver's, the paper's 0.5).
    mu_ratio_err, threshold_velocity_err : float
        Their standard errors (independent).

    Returns
    -------
    (T_sat, error) : tuple of float

    Notes
    -----
    T_sat = √(μ_s/μ_d) 2 ρ_p d / (3 C_d^∞ ρ_f u_d) (Eq. 51), so
    (δT/T)² = (δr/2r)² + (δu_d/u_d)².  With u_d of Eq. 36 this is
    :func:`sedtrans.analysis.saturation_time`, which reduces to s/√(3 C_d^∞ μ_d (s − 1)):
    μ_s drops out.  Eq. 51 neglects the Reynolds dependence of the drag (Eq. 4); see
    :func:`drag_law_saturation_time`.
    """
    cd = column.ColumnParams.cd_inf if cd_inf is None else cd_inf
    if not (mu_ratio > 0 and threshold_velocity > 0 and density_ratio > 1 and cd > 0):
        return math.nan, math.nan
    t = math.sqrt(mu_ratio) * 2.0 * density_ratio / (3.0 * cd * threshold_velocity)
    return t, t * math.hypot(0.5 * mu_ratio_err / mu_ratio, threshold_velocity_err / threshold_velocity)


def slip_velocity(mu_d: float, density_ratio: float, reynolds: float, cd_inf: float | None = None,
                  Ru_c: float | None = None) -> float:
    """u − ū^p of a grain sliding at steady speed (Eq. 35's friction balanced by the drag of
    Eq. 4 at its own particle Reynolds number), in √(gd).

    Notes
    -----
    C_d(R_u) v² = (4/3) μ_d (s − 1) g d (Eqs. 34-35 with C_d(R_u) of Eq. 4 for C_d^∞), and
    C_d v² = (√C_d^∞ v + √(R_u^c ν v/d))², so y = √v solves √C_d^∞ y² + √(R_u^c ν/d) y −
    √((4/3) μ_d (s−1) g d) = 0 (as :func:`sedtrans.analysis.terminal_velocity`), ν from R_e
    (Eq. 28).  With C_d = C_d^∞ alone it is √(μ_d/μ_s) u_d of Eq. 37.
    """
    nu = math.sqrt(density_ratio - 1.0) / reynolds
    a = math.sqrt(column.ColumnParams.cd_inf if cd_inf is None else cd_inf)
    b = math.sqrt((column.ColumnParams.Ru_c if Ru_c is None else Ru_c) * nu)
    c = math.sqrt(4.0 / 3.0 * mu_d * (density_ratio - 1.0))
    y = (-b + math.sqrt(b * b + 4.0 * a * c)) / (2.0 * a)
    return y * y


def drag_law_saturation_time(mu_d: float, density_ratio: float, reynolds: float, cd_inf: float | None = None,
                             Ru_c: float | None = None) -> float:
    """Eq. 50 linearised about the steady slip with the drag law of Eq. 4, in √(d/g).

    Notes
    -----
    Eq. 50 with C_d(R_u) in place of C_d^∞: dv/dt = −(3 ρ_f/(4 ρ_p d)) d(C_d v²)/dv δv about
    the slip v of :func:`slip_velocity`.  With C_d v² = (a v + b √v)², a = √C_d^∞,
    b = √(R_u^c ν/d), d(C_d v²)/dv = 2 C_d v (a + b/(2√v))/(a + b/√v), so

        T_sat = 2 s d / (3 C_d(R_u) v F),   F = (a + b/(2√v))/(a + b/√v) ∈ [1/2, 1],

    equal to Eq. 51 (with u_d of Eq. 36) when b = 0.  At the paper's R_e = 10 in water the
    grains slide at R_u ≈ 4, where C_d ≈ 10 C_d^∞: the drag relaxes the grains several
    times faster than Eq. 51 says.  Like Eq. 51, a model of bed load (sliding grains).
    """
    cd_inf = column.ColumnParams.cd_inf if cd_inf is None else cd_inf
    Ru_c = column.ColumnParams.Ru_c if Ru_c is None else Ru_c
    a, b = math.sqrt(cd_inf), math.sqrt(Ru_c * math.sqrt(density_ratio - 1.0) / reynolds)
    v = slip_velocity(mu_d, density_ratio, reynolds, cd_inf, Ru_c)
    cd = (a + b / math.sqrt(v)) ** 2
    factor = (a + 0.5 * b / math.sqrt(v)) / (a + b / math.sqrt(v))
    return 2.0 * density_ratio / (3.0 * cd * v * factor)


def spin_up_time(z, phi, u_from, u_to, ustar_from: float, ustar_to: float) -> float:
    """The fluid column's spin-up time after a step of u_*, from its two steady profiles; √(d/g).

    Parameters
    ----------
    z : array (m,)
        Heights of the profile nodes (d), increasing, from inside the bed to the top.
    phi : array (m,)
        Volume fraction φ (the bed's; taken the same before and after).
    u_from, u_to : array (m,)
        The steady fluid velocity before and after the step (√(gd)).
    ustar_from, ustar_to : float
        u_* before and after (√(gd)).

    Notes
    -----
    With its inertia the column obeys d/dt ∫ρ_f(1 − φ)u dz = ρ_f u_*² − τ^f(zlo) − Σf_p/A
    (Eq. 7 integrated over the column).  After a step of u_* the right side jumps by
    ρ_f Δ(u_*²) and relaxes to 0 while the column takes up ΔP = ρ_f ∫(1 − φ)(u_to − u_from) dz;
    if it relaxes as exp(−t/T), its integral is ρ_f Δ(u_*²) T, so

        T = ∫(1 − φ)(u_to − u_from) dz / (u_*,to² − u_*,from²)

    (trapezoidal rule on the nodes).  For a log profile u = (u_*/κ) ln(z/z0) over a
    height H this is H (ln(H/z0) − 1)/(κ (u_*,from + u_*,to)): the time is set by the
    column's height and its whole velocity, not by the grains.  Without inertia (the
    paper's steady column) the fluid follows u_* at once.
    """
    z, phi, du = (np.asarray(a, float) for a in (z, phi, np.asarray(u_to, float) - np.asarray(u_from, float)))
    dq = ustar_to ** 2 - ustar_from ** 2
    if dq == 0.0:
        return math.nan
    f = (1.0 - phi) * du
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(z)) / dq)
