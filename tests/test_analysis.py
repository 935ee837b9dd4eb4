"""Pure analysis functions against cases with known answers."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sedtrans import analysis, blocking


def test_block_means_of_a_ramp():
    t = np.arange(0, 10, 0.1)
    starts, means = analysis.block_means(t, t, 2.0)
    np.testing.assert_allclose(starts, [0, 2, 4, 6, 8])
    np.testing.assert_allclose(means, [0.95, 2.95, 4.95, 6.95, 8.95], atol=1e-12)


def test_blocking_error_of_white_noise_is_the_naive_error():
    rng = np.random.default_rng(1)
    x = rng.normal(0.0, 1.0, 64000)
    t = np.arange(len(x)) * 0.01
    mean, err, n = analysis.mean_and_error(t, x, 1.0)
    assert err == pytest.approx(1.0 / math.sqrt(len(x)), rel=0.3)
    assert abs(mean) < 4 * err


def test_mean_and_error_sees_correlations_longer_than_a_block():
    """AR(1) with correlation time 20 blocks of 0.1: the naive error of the blocks is ~6 times
    too small; mean_and_error's is the window estimate of sedtrans.blocking (tests/test_blocking.py
    checks it against the closed form), and counts the blocks."""
    rng = np.random.default_rng(2)
    n, a = 40000, math.exp(-0.01 / 2.0)          # samples every 0.01, correlation time 2.0
    x = np.empty(n)
    x[0] = 0.0
    noise = rng.normal(0.0, math.sqrt(1 - a * a), n)
    for i in range(1, n):
        x[i] = a * x[i - 1] + noise[i]
    t = np.arange(n) * 0.01
    _, means = analysis.block_means(t, x, 0.1)
    naive = means.std(ddof=1) / math.sqrt(len(means))
    mean, err, blocks = analysis.mean_and_error(t, x, 0.1)
    true = math.sqrt(2 * 2.0 / (n * 0.01))       # sigma^2 * 2 tau / T
    assert naive < 0.3 * true
    w = blocking.window(t, x)
    assert (mean, err, blocks) == (w.mean, w.error, 4000)
    assert err > 0.6 * true


def test_steady_start_finds_the_end_of_a_relaxation():
    rng = np.random.default_rng(3)
    t = np.arange(0, 300, 0.1)
    q = 1.0 - np.exp(-t / 10.0) + rng.normal(0, 0.05, len(t))
    t0 = analysis.steady_start(t, q, 5.0, min_transient=5.0)
    assert t0 is not None and 30.0 <= t0 <= 80.0       # exp(-3) .. exp(-8) of the initial gap


def test_steady_start_waits_while_the_series_drifts():
    t = np.arange(0, 100, 0.1)
    assert analysis.steady_start(t, 0.01 * t, 5.0) is None


def test_surface_height_interpolates_the_half_bed_fraction():
    z = np.linspace(-5, 5, 101)
    phi = 0.3 * (1 - np.tanh(z - 0.7))
    assert analysis.surface_height(z, phi, 0.6) == pytest.approx(0.7, abs=1e-3)


def test_transport_layer_of_a_one_sided_exponential():
    """theta ~ exp(-z/L) on z >= 0: centre L and thickness L (Eq. 30)."""
    z = np.linspace(0, 200, 200001)
    zbar, lam = analysis.transport_layer(z, np.exp(-z / 7.0))
    assert zbar == pytest.approx(7.0, rel=1e-4)
    assert lam == pytest.approx(7.0, rel=1e-4)


def test_roughness_length_of_an_exact_log_law():
    z = np.geomspace(1, 1000, 50)
    u = 0.3 / 0.4 * np.log(z / 0.05)
    assert analysis.roughness_length(z, u, 0.3, 10, 500, kappa=0.4) == pytest.approx(0.05, rel=1e-12)


def test_moving_grains_of_equal_velocities_count_them():
    u = np.r_[np.full(30, 2.0), np.zeros(70)]
    n, ubar = analysis.moving_grains(u.sum(), (u**2).sum(), area=10.0)
    assert n == pytest.approx(3.0) and ubar == pytest.approx(2.0)


def test_saturated_flux_units():
    # sum V u = 6 over area 10 with phi_b 0.6: q = 1 d sqrt(gd); s = 5 -> 1/2 in d sqrt((s-1) g d)
    assert analysis.saturated_flux(6.0, 10.0, 0.6, 5.0) == pytest.approx(0.5)


def test_terminal_velocity_limits():
    # Stokes (C_d^inf = 0): w = (s-1) g d^2 / (18 nu)
    assert analysis.terminal_velocity(2.0, 1.0, cd_inf=0.0) == pytest.approx(1 / 18, rel=1e-12)
    # inviscid: w = sqrt(4 (s-1) g d / (3 C_d^inf))
    assert analysis.terminal_velocity(2.0, 1e-12) == pytest.approx(math.sqrt(8 / 3), rel=1e-5)


def test_exchange_decay_counts_the_initially_moving_grains():
    u = np.zeros((3, 10))
    u[0, :4] = 1.0
    u[1, :2] = 1.0
    t, nt = analysis.exchange_decay([5.0, 6.0, 7.0], u, area=2.0)
    np.testing.assert_allclose(t, [0, 1, 2])
    np.testing.assert_allclose(nt, [2.0, 1.0, 0.0])


def test_time_averaged_bin_sums_are_exact_averages_of_the_sums():
    """Records of (mean count, per-grain mean) per bin, as fix ave/spatial writes them with
    norm all: count x mean is each record's average bin sum, and the time average of those
    is the average of the sums, not the product of the averages."""
    rng = np.random.default_rng(1)
    sums = rng.uniform(0, 5, (40, 7))          # true average bin sum of each record
    count = rng.integers(1, 9, (40, 7)).astype(float)
    (avg,) = analysis.time_averaged_bin_sums(count, sums / count)
    np.testing.assert_allclose(avg, sums.mean(axis=0), rtol=1e-14)
    naive = count.mean(axis=0) * (sums / count).mean(axis=0)
    assert np.max(np.abs(naive / sums.mean(axis=0) - 1)) > 0.05


def test_bed_sorting_finds_large_grains_on_top_and_the_median_height():
    # 100 grains: diameters 0.8..1.2 rising with height, so the top 15 are the 15 largest
    z = np.linspace(0.0, 9.9, 100)
    d = np.linspace(0.8, 1.2, 100)
    rng = np.random.default_rng(3)
    order = rng.permutation(100)  # the order of the grains does not matter
    d_top, z_med = analysis.bed_sorting(z[order], d[order], 0.15)
    assert d_top == pytest.approx(d[-15:].mean(), rel=1e-14)
    assert z_med == pytest.approx(4.95, rel=1e-14)
    # a well-mixed bed: the top has the mean diameter on average
    mixed = rng.uniform(0.8, 1.2, 200_000)
    assert analysis.bed_sorting(rng.uniform(0, 10, 200_000), mixed)[0] == pytest.approx(1.0, abs=3e-3)
    with pytest.raises(ValueError, match="top_fraction = 0"):
        analysis.bed_sorting(z, d, 0)
    with pytest.raises(ValueError, match="same nonzero length"):
        analysis.bed_sorting(z, d[:5])
