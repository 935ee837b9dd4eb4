"""The Rouse profile and its fit (sedtrans.suspension) on synthetic profiles."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sedtrans.suspension import PHI_MAX, fit_rouse, rouse_exponent, rouse_profile, rouse_range

KAPPA, USTAR = 0.4, 1.0


@pytest.mark.parametrize("depth", [100.0, math.inf], ids=["channel", "constant-stress"])
def test_rouse_profile_solves_the_balance_of_settling_and_turbulent_diffusion(depth):
    """w_s c + K dc/dz = 0 with K = kappa u_* z (1 - z/H) integrated numerically (RK45 to
    1e-10) from c(a) = c_a, against the closed form, for P = 0.8."""
    ws, a, ca = 0.32, 2.0, 0.01
    P = rouse_exponent(ws, USTAR, KAPPA)
    assert P == pytest.approx(0.8)
    K = (lambda z: KAPPA * USTAR * z * (1 - z / depth)) if math.isfinite(depth) else (lambda z: KAPPA * USTAR * z)
    z = np.linspace(a, 90.0, 50)
    sol = solve_ivp(lambda zz, c: -ws * c / K(zz), (a, 90.0), [ca], t_eval=z, rtol=1e-10, atol=0)
    np.testing.assert_allclose(rouse_profile(z, a, ca, P, depth), sol.y[0], rtol=1e-8)


def _synthetic(rng, P, depth, total=200_000, a=2.0):
    """Grain counts in 20 log-spaced bins of [a, 80], Poisson with the mean the Rouse
    profile at the bin's centre times its width (the bin mean of c differs from the
    centre value: a bias of 0.09% in P for these bins in the channel, 0.4 of the standard
    error, which is not what this fit is tested for)."""
    edges = np.geomspace(a, 80.0, 21)
    zc = np.sqrt(edges[1:] * edges[:-1])
    mean = rouse_profile(zc, a, 1.0, P, depth) * np.diff(edges)
    counts = rng.poisson(total * mean / mean.sum())
    return zc, counts / np.diff(edges), counts


@pytest.mark.parametrize("depth", [100.0, math.inf], ids=["channel", "constant-stress"])
def test_fit_recovers_the_rouse_number_with_honest_errors(depth):
    """200 synthetic Poisson profiles of P = 0.8 (2e5 grains in 20 bins each): the fitted P scatters about 0.8 as its
    quoted standard error says (z-scores: mean within 0.3, standard deviation within
    0.8-1.25, the 3.5-sigma range of a 200-sample mean and spread), and each fit's chi^2_red
    is near 1.  Measured: z-scores 0.07 +- 0.98 (channel), 0.15 +- 1.01 (constant stress),
    mean chi^2_red 1.03 and 1.02."""
    rng = np.random.default_rng(3)
    zscores, chi2 = [], []
    for _ in range(200):
        z, c, n = _synthetic(rng, 0.8, depth)
        fit = fit_rouse(z, c, depth, counts=n)
        assert fit.ok and fit.n_points == 20
        zscores.append((fit["exponent"] - 0.8) / fit.error("exponent"))
        chi2.append(fit.chi2_red)
    zscores = np.array(zscores)
    assert abs(zscores.mean()) < 0.3
    assert 0.8 < zscores.std(ddof=1) < 1.25
    assert 0.8 < np.mean(chi2) < 1.25


def test_fit_without_counts_uses_the_scatter_and_the_reference_height():
    """An exact profile (no noise) gives P and c(a) to round-off at the given a."""
    z = np.geomspace(3.0, 50.0, 15)
    fit = fit_rouse(z, rouse_profile(z, 5.0, 0.02, 1.3, 60.0), 60.0, reference_height=5.0)
    assert fit["exponent"] == pytest.approx(1.3, rel=1e-12)
    assert fit["reference_concentration"] == pytest.approx(0.02, rel=1e-12)
    assert fit.extra["reference_height"] == 5.0


def test_fit_leaves_out_empty_bins_and_says_when_too_few_are_left():
    z = np.array([1.0, 2.0, 4.0, 8.0])
    fit = fit_rouse(z, [0.1, 0.05, 0.0, 0.0125])
    assert fit.ok and fit.n_points == 3 and fit["exponent"] == pytest.approx(1.0)
    bad = fit_rouse(z, [0.1, 0.0, 0.0, 0.0])
    assert not bad.ok and math.isnan(bad["exponent"]) and "needs 2" in bad.reason


@pytest.mark.parametrize("z, depth, message", [
    ([1.0, 120.0], 100.0, r"z = 120(\.0)? is out of range: the Rouse profile holds for 0 < z < depth = 100"),
    ([-1.0, 2.0], math.inf, r"z = -1(\.0)? is out of range"),
    ([1.0, 2.0], 0.0, r"depth = 0(\.0)? is out of range: must be > 0"),
])
def test_heights_outside_the_flow_are_errors_naming_them(z, depth, message):
    with pytest.raises(ValueError, match=message):
        rouse_profile(z, 1.0, 1.0, 1.0, depth)


def test_rouse_range_keeps_the_dilute_bins_where_the_fluid_carries_the_stress():
    """A profile with a dense bed (phi 0.6), a transport layer where the grains carry the
    stress, and a dilute suspension above: the mask is the suspension only."""
    z = np.linspace(0.5, 40.0, 80)
    phi = np.where(z < 5, 0.6, 0.02 * np.exp(-(z - 5) / 3))
    tau = 1.0 - np.exp(-np.maximum(z - 5, 0) / 2)  # tau^p/(rho u_*^2) = exp(-(z - 5)/2)
    mask = rouse_range(phi, tau, 1.0)
    expected = (phi <= PHI_MAX) & (z >= 5 + 2 * np.log(20.0))
    np.testing.assert_array_equal(mask, expected)
    assert mask.any() and not mask.all()
