"""The error of a window mean (sedtrans.blocking) against AR(1) series, whose standard error of
the mean is known in closed form: the estimate, its correlation time, the coverage of its 95%
intervals over many independent windows, and the undercoverage of the estimator used before."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal, stats

from sedtrans import analysis, blocking

DT = 0.1   # the sampling interval of a run's time series (RunControl.timeseries_interval)


def ar1(windows: int, samples: int, tau: float, rng) -> np.ndarray:
    """``windows`` independent stationary AR(1) series x_k = ρ x_{k−1} + ε of unit variance,
    ρ = exp(−DT/tau)."""
    rho = math.exp(-DT / tau)
    x = signal.lfilter([1.0], [1.0, -rho], rng.standard_normal((windows, samples)) * math.sqrt(1 - rho * rho), axis=1)
    return x + rng.standard_normal((windows, 1)) * rho ** np.arange(1, samples + 1)   # a stationary start


def ar1_standard_error(samples: int, tau: float) -> float:
    """Exact standard error of the mean of n samples of a unit-variance AR(1) series:
    Var = (1/n) [(1+ρ)/(1−ρ) − 2ρ(1−ρⁿ)/(n(1−ρ)²)]."""
    rho = math.exp(-DT / tau)
    n = samples
    return math.sqrt(((1 + rho) / (1 - rho) - 2 * rho * (1 - rho**n) / (n * (1 - rho) ** 2)) / n)


def ar1_correlation_time(tau: float) -> float:
    """Integrated correlation time DT (1+ρ)/(2(1−ρ)) of the AR(1) series (err² = σ² 2 τ_int / T)."""
    rho = math.exp(-DT / tau)
    return DT * (1 + rho) / (2 * (1 - rho))


def binomial_band(p: float, n: int, sigmas: float = 3.0) -> float:
    return sigmas * math.sqrt(p * (1 - p) / n)


@pytest.mark.parametrize("tau", [0.5, 2.0, 10.0])
def test_error_of_a_long_ar1_series_is_the_analytic_one_within_its_own_uncertainty(tau):
    """One series of 2000 correlation times (T/τ = 2000): plateau, the standard error within 3
    of its own standard uncertainties of the closed form, τ_int likewise (τ_int ∝ err²).
    (Over 40 seeds the deviation in those uncertainties has mean −0.2 to −0.3 and spread 1.15.)"""
    samples = int(2000 * tau / DT)
    x = ar1(1, samples, tau, np.random.default_rng(1))[0]
    w = blocking.window_mean(x, DT)
    true = ar1_standard_error(samples, tau)
    assert w.plateau, w.reason
    assert abs(w.error - true) <= 3 * w.error_uncertainty
    assert abs(w.correlation_time - ar1_correlation_time(tau)) <= 3 * 2 * w.error_uncertainty / w.error \
        * w.correlation_time
    assert w.block >= 4 * blocking.BLOCKS_PER_CORRELATION * 0.5 * w.correlation_time


def test_white_noise_has_half_a_sampling_interval_of_correlation():
    x = np.random.default_rng(1).standard_normal(20000)
    w = blocking.window_mean(x, DT)
    assert w.plateau
    assert w.error == pytest.approx(1 / math.sqrt(20000), rel=3 / math.sqrt(2 * (w.blocks - 1)))
    assert w.correlation_time == pytest.approx(DT / 2, rel=0.3)


@pytest.mark.parametrize("tau,duration", [(2.0, 1600.0), (0.5, 400.0)])
def test_95_percent_intervals_cover_the_true_mean_in_95_percent_of_windows(tau, duration):
    """2000 independent windows of 800 correlation times: at least 95% reach a plateau, and
    their 95% intervals cover the true mean (0) in 95% of them, within 3 binomial standard
    deviations (±1.5%)."""
    windows = 2000
    x = ar1(windows, int(duration / DT), tau, np.random.default_rng(7))
    ws = [blocking.window_mean(row, DT) for row in x]
    plateau = np.array([w.plateau for w in ws])
    covered = np.array([w.covers(0.0) for w in ws])
    assert plateau.mean() >= 0.95
    assert abs(covered[plateau].mean() - 0.95) <= binomial_band(0.95, int(plateau.sum()))
    rel = np.array([w.error for w in ws]) / ar1_standard_error(x.shape[1], tau)
    assert abs(rel.mean() - 1.0) < 0.03      # unbiased to ~1% (the blocks are >= 40 tau)


def test_the_fixed_five_unit_blocking_undercovers_default_windows_which_the_new_one_refuses():
    """Windows of 200 (a default run's averaging) of a series with τ = 10: the estimator used
    before (blocks of 5 merged while 8 remain, so at most 25 long) covers the mean in ~82% of
    them; the new one finds no plateau in them and says its error is a lower bound."""
    windows, tau, duration = 1000, 10.0, 200.0
    x = ar1(windows, int(duration / DT), tau, np.random.default_rng(3))
    t = np.arange(x.shape[1]) * DT
    old = np.array([abs(m) <= 1.96 * e for m, e, _ in (blocking.fixed_block_error(t, row, 0.0, duration)
                                                        for row in x)])
    print(f"fixed 5-blocking: 95% intervals cover the mean in {old.mean():.1%} of {windows} windows of "
          f"{duration:g} (tau = {tau:g})")
    assert old.mean() < 0.95 - binomial_band(0.95, windows)
    ws = [blocking.window_mean(row, DT) for row in x]
    assert np.mean([w.plateau for w in ws]) <= 0.05
    assert all("lower bound" in w.reason for w in ws if not w.plateau)


def test_a_component_slower_than_the_window_is_invisible_to_it():
    """What no estimate from one window can do: fast noise (τ = 1) plus a slow AR(1) (τ = 100,
    10% of the variance but 2/3 of the error).  A window of 500 finds the fast plateau and
    its error is less than half the true one; a window of 40,000 sees the slow part too.
    Hence the coverage check of long runs (sedtrans.reproduce coverage)."""
    rng = np.random.default_rng(5)
    fast = ar1(1, 400_000, 1.0, rng)[0]
    slow = ar1(1, 400_000, 100.0, rng)[0] * math.sqrt(0.1)

    def true(samples):
        return math.hypot(ar1_standard_error(samples, 1.0), math.sqrt(0.1) * ar1_standard_error(samples, 100.0))

    short = blocking.window_mean((fast + slow)[:5000], DT)
    assert short.error < 0.5 * true(5000)
    full = blocking.window_mean(fast + slow, DT)
    assert full.plateau and abs(full.error - true(400_000)) <= 3 * full.error_uncertainty


def test_degenerate_windows():
    w = blocking.window_mean([], DT)
    assert math.isnan(w.mean) and not w.plateau and w.reason == "no samples"
    few = blocking.window_mean([1.0, 2.0, 3.0], DT)
    assert few.mean == 2.0 and math.isnan(few.error) and "needs at least 8" in few.reason
    flat = blocking.window_mean(np.full(100, 0.3), DT)
    assert flat.plateau and flat.error == 0.0 and flat.interval() == (0.3, 0.3)
    with pytest.raises(ValueError, match="1 non-finite sample"):
        blocking.window_mean([1.0, math.nan] + [0.0] * 10, DT)
    with pytest.raises(ValueError, match="dt = 0"):
        blocking.window_mean(np.zeros(10), 0.0)
    with pytest.raises(ValueError, match="confidence = 1.5"):
        flat.interval(1.5)


def test_window_takes_the_samples_in_the_half_open_interval():
    t = np.arange(0, 100, DT)
    x = np.where(t < 50, 1.0, 3.0)
    assert blocking.window(t, x, 50.0, 60.0).mean == 3.0
    assert blocking.window(t, x, 40.0, 50.0).mean == 1.0
    assert blocking.window(t, x).samples == len(t)


def test_interval_uses_students_t_with_the_blocks_degrees_of_freedom():
    x = np.random.default_rng(2).standard_normal(4000)
    w = blocking.window_mean(x, DT)
    lo, hi = w.interval(0.95)
    assert (hi - lo) / 2 == pytest.approx(stats.t.ppf(0.975, w.blocks - 1) * w.error, rel=1e-12)


def test_moving_grain_errors_are_the_spread_of_windows():
    """n and ū of Eqs. 32-33 from correlated sums: the delta-method errors of
    analysis.moving_grains_with_errors match the spread of n and ū over 400 independent
    windows (within 15%, the spread's own uncertainty being 3.5%)."""
    rng = np.random.default_rng(9)
    windows, samples = 400, 8000
    a = 1.0 + 0.2 * ar1(windows, samples, 1.0, rng)            # number of moving grains, fluctuating
    su = 30.0 * a * (1.0 + 0.05 * ar1(windows, samples, 0.5, rng))
    su2 = 45.0 * a * (1.0 + 0.05 * ar1(windows, samples, 0.5, rng))
    t = np.arange(samples) * DT
    rows = np.array([analysis.moving_grains_with_errors(t, su[i], su2[i], 10.0, 0.0, samples * DT)
                     for i in range(windows)])
    assert np.std(rows[:, 0], ddof=1) == pytest.approx(np.median(rows[:, 1]), rel=0.15)
    assert np.std(rows[:, 2], ddof=1) == pytest.approx(np.median(rows[:, 3]), rel=0.15)
