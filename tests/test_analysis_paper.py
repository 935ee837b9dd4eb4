"""The paper's analysis (Secs. III-V) on synthetic data with known answers, and the
degenerate cases, which give NaN with a reason (never a wrong number)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sedtrans import analysis as an

RNG = np.random.default_rng(10)


# ---- transport layer, moving grains --------------------------------------------

@pytest.mark.parametrize("length", [0.7, 50.0])
def test_exponential_flux_profile_has_its_decay_length_as_lambda(length):
    """ϑ ∝ exp(−z/L) on z ≥ 0 (Fig. 7b): z̄ = L and λ = L (Eq. 30); the grid resolves
    L = 0.7 d with 1e4 points per L, so the trapezoid error is < 1e-6."""
    z = np.linspace(0.0, 40 * length, 400001)
    zbar, lam = an.transport_layer(z, np.exp(-z / length))
    assert zbar == pytest.approx(length, rel=1e-5) and lam == pytest.approx(length, rel=1e-5)


def test_no_transport_gives_no_transport_layer():
    z = np.linspace(-3, 10, 131)
    assert all(math.isnan(v) for v in an.transport_layer(z, np.zeros_like(z)))


def test_one_moving_grain_is_counted_as_one():
    """Eqs. 32-33 with a single grain moving at 1.7 in a 12 d² box: n = 1/12, ū = 1.7."""
    u = np.r_[1.7, np.zeros(99)]
    n, ubar = an.moving_grains(u.sum(), (u**2).sum(), area=12.0)
    assert n == pytest.approx(1 / 12, rel=1e-14) and ubar == pytest.approx(1.7, rel=1e-14)


def test_seed_average_takes_the_seed_spread_when_it_exceeds_the_run_errors():
    """The issue's three seeds: 0.329, 0.319, 0.279 with within-run errors 0.005."""
    mean, err = an.seed_average([0.329, 0.319, 0.279], [0.005] * 3)
    assert mean == pytest.approx(0.309, abs=1e-12)
    assert err == pytest.approx(np.std([0.329, 0.319, 0.279], ddof=1) / math.sqrt(3), rel=1e-12)
    assert an.seed_average([0.3, 0.3], [0.01, 0.01])[1] == pytest.approx(math.sqrt(2) * 0.01 / 2)
    assert all(math.isnan(v) for v in an.seed_average([], []))


# ---- threshold from the flux ------------------------------------------------------

def test_linear_flux_gives_its_threshold_exactly():
    """q = 2.5 (Θ − 0.004): Θ_d = 0.004, A = 2.5 to round-off; the q = 0 runs below
    threshold do not enter."""
    th = np.array([0.002, 0.003, 0.006, 0.01, 0.02, 0.05])
    q = np.clip(2.5 * (th - 0.004), 0, None)
    f = an.dynamic_threshold(th, q, np.full(len(th), 1e-3))
    assert f.ok and f.n_points == 4
    assert f["shields_threshold"] == pytest.approx(0.004, rel=1e-10)
    assert f["amplitude"] == pytest.approx(2.5, rel=1e-10)


def test_noisy_linear_flux_threshold_is_within_its_error():
    """Noise of 2% of q_max on 8 points: the fitted Θ_d is within 3 of its standard
    errors of the truth (fixed seed; the error itself is ~1e-3)."""
    th = np.linspace(0.01, 0.05, 8)
    err = np.full(len(th), 0.002)
    q = 2.0 * (th - 0.005) + RNG.normal(0, 0.002, len(th))
    f = an.dynamic_threshold(th, q, err)
    assert abs(f["shields_threshold"] - 0.005) < 3 * f.error("shields_threshold")
    assert 1e-4 < f.error("shields_threshold") < 3e-3


def test_rescaled_bed_load_flux_gives_its_threshold():
    """q = 1.8 √Θ (Θ − 0.12) (Eq. 41's form): the line of q/√Θ (Fig. 5a) crosses 0 at 0.12."""
    th = np.linspace(0.15, 0.5, 6)
    f = an.dynamic_threshold(th, 1.8 * np.sqrt(th) * (th - 0.12), form="eq41")
    assert f["shields_threshold"] == pytest.approx(0.12, rel=1e-10) and f["amplitude"] == pytest.approx(1.8)


def test_bed_load_model_fit_recovers_its_parameters():
    """Eq. 40 with Θ_d = 0.12, μ_d = 1, μ_s = 6, φ_b = 0.57: the fit returns them (to 1e-4:
    noise-free data, curve_fit's tolerance)."""
    th = np.array([0.14, 0.16, 0.2, 0.25, 0.3, 0.4, 0.5])
    q = an.bed_load_flux(th, 0.12, 1.0, 6.0, 0.57)
    f = an.dynamic_threshold(th, q, 0.01 * q, form="eq40", phi_bed=0.57)
    assert f.ok, f.reason
    assert f["shields_threshold"] == pytest.approx(0.12, rel=1e-4)
    assert f["mu_d"] == pytest.approx(1.0, rel=1e-3) and f["mu_s"] == pytest.approx(6.0, rel=1e-3)
    assert f["mu_ratio"] == pytest.approx(6.0, rel=1e-3)


@pytest.mark.parametrize("form", ["eq46", "eq41", "eq40"])
def test_no_transport_gives_no_threshold(form):
    f = an.dynamic_threshold([0.1, 0.2, 0.3, 0.4], [0.0, 0.0, 0.0, 0.0], form=form)
    assert not f.ok and "no transport" in f.reason and math.isnan(f["shields_threshold"])


@pytest.mark.parametrize("form,points,needed", [("eq46", 1, "needs 2"), ("eq40", 3, "needs at least 4")])
def test_fewer_points_than_parameters_give_no_threshold(form, points, needed):
    th = np.linspace(0.2, 0.4, points)
    f = an.dynamic_threshold(th, th - 0.1, form=form)
    assert not f.ok and needed in f.reason and math.isnan(f["shields_threshold"])


def test_unknown_threshold_form_is_refused():
    with pytest.raises(ValueError, match="form = 'eq99'"):
        an.dynamic_threshold([0.1, 0.2], [0.1, 0.2], form="eq99")


# ---- friction coefficients -------------------------------------------------------

def test_friction_coefficients_of_the_bed_load_model():
    """n and ū from Eqs. 39 and 38 with Θ_d = 0.12, μ_d = 1, μ_s = 6, s = 2: the fits give
    them back to round-off (lines through exact points)."""
    th = np.array([0.15, 0.2, 0.3, 0.4, 0.5])
    n = an.moving_grain_density(th, 0.12, 1.0)
    u = an.bed_load_grain_velocity(th, 0.12, 1.0, 6.0, 2.0)
    f = an.friction_coefficients(th, n, None, u, None, density_ratio=2.0)
    assert f.ok, f.reason
    assert f["shields_threshold"] == pytest.approx(0.12, rel=1e-10)
    assert f["mu_d"] == pytest.approx(1.0, rel=1e-10)
    assert f["mu_ratio"] == pytest.approx(6.0, rel=1e-8) and f["mu_s"] == pytest.approx(6.0, rel=1e-8)
    assert f["mu_s_eq36"] == pytest.approx(6.0, rel=1e-8)


def test_grain_velocity_independent_of_shields_gives_no_friction_ratio():
    """Saltation (Eq. 45): ū constant, so Eq. 38 has no μ_s/μ_d; the slope is 0."""
    th = np.array([0.01, 0.02, 0.03, 0.05])
    f = an.fit_grain_velocity(th, np.full(4, 20.0), None, 0.004, 2000.0)
    assert not f.ok and "no μ_s/μ_d" in f.reason and math.isnan(f["mu_ratio"])
    assert f["slope"] == pytest.approx(0.0, abs=1e-9)


# ---- exponents and scalings ------------------------------------------------------

@pytest.mark.parametrize("beta", [1.0, 1.5])
def test_flux_exponent_of_the_asymptotic_forms(beta):
    """q = 3 Θ^(β−1) (Θ − Θ_d) exactly: the exponent is β (Eqs. 41, 46)."""
    th = np.linspace(0.2, 0.5, 6)
    q = 3.0 * th ** (beta - 1) * (th - 0.1)
    f = an.flux_exponent(th, q, 0.01 * q, shields_threshold=0.1)
    assert f["exponent"] == pytest.approx(beta, abs=1e-10)


def test_plain_power_law_and_its_degenerate_case():
    x = np.array([2.0, 20.0, 200.0, 2000.0])
    f = an.power_law_fit(x, 0.3 * x**1.1)
    assert f["exponent"] == pytest.approx(1.1, rel=1e-12) and f["prefactor"] == pytest.approx(0.3, rel=1e-10)
    g = an.power_law_fit([2.0], [1.0])
    assert not g.ok and math.isnan(g["exponent"])


def test_a_power_law_through_a_value_at_zero_within_its_error_is_refused_not_raised():
    """Θ_d of the quick campaign's air runs: 2.7e-18 ± 0.0025 (a free zero at its bound) beside
    water's 0.084 ± 0.10: the log-log weights leave the line undetermined."""
    g = an.power_law_fit([2.0, 2000.0], [0.084, 2.7e-18], [0.10, 0.0025])
    assert not g.ok and "undetermined" in g.reason and math.isnan(g["exponent"])
    # the same with water's error at 0.146 (the quick store without one water run): the normal
    # matrix inverts, to negative variances (round-off), which used to raise a math domain error
    g = an.power_law_fit([2.0, 2000.0], [0.08422159145707274, 2.69854474370363e-18],
                         [0.14617095318093734, 0.002466342000915535])
    assert not g.ok and "undetermined" in g.reason and math.isnan(g["exponent"])


def test_transport_layer_proportional_to_the_drag_length():
    """λ = 0.025 s d for s ≥ 100, λ ≈ d below (Fig. 8): exponent 1, prefactor 0.025."""
    s = np.array([2.0, 10.0, 100.0, 500.0, 2000.0])
    lam = np.where(s >= 100, 0.025 * s, 1.0)
    f = an.transport_layer_scaling(s, lam)
    assert f["exponent"] == pytest.approx(1.0, abs=1e-10) and f["drag_length_ratio"] == pytest.approx(0.025)


def test_transport_layer_scaling_on_two_points_is_refused():
    """s = 200 and 2000 only (the quick campaign): the line through them has no error bar."""
    f = an.transport_layer_scaling([2.0, 20.0, 200.0, 2000.0], [0.6, 1.0, 5.5, 32.0])
    assert not f.ok and math.isnan(f["exponent"])
    assert "2 density ratios (s = 200, 2000)" in f.reason and "beta = 0.765" in f.reason and "needs 3" in f.reason


# ---- roughness and focal point ---------------------------------------------------

def test_log_profile_gives_its_roughness():
    z = np.geomspace(0.5, 500, 200)
    f = an.log_layer_fit(z, 0.2 / 0.4 * np.log(z / 0.03), 0.2, 5.0, 50.0)
    assert f.ok and f["z0"] == pytest.approx(0.03, rel=1e-12) and f["kappa_fit"] == pytest.approx(0.4, rel=1e-10)


def test_profile_roughness_starts_above_the_grains():
    """Grains carry stress up to z = 8 d: the fit starts there and finds the log law above."""
    z = np.geomspace(0.1, 400, 300)
    ustar, rho = 0.3, 1.0
    u = ustar / 0.4 * np.log(z / 0.2)
    tau_p = np.where(z < 8.0, 0.5 * rho * ustar**2, 0.0)
    u_disturbed = np.where(z < 8.0, 0.0, u)          # nothing logarithmic below 8 d
    f = an.profile_roughness(z, u_disturbed, tau_p, ustar, rho)
    assert f.ok and f["z0"] == pytest.approx(0.2, rel=1e-10)


def test_log_region_starts_above_the_buffer_layer_when_the_viscosity_is_given():
    """u steeper than the log law (κ_eff = 0.3) below z u_*/ν = 50 (here 25 d), logarithmic above
    with z0 = 0.1: without ν the fit from 5 d sees the buffer layer and refuses it; with ν it
    starts at 25 d and finds z0."""
    ustar, nu = 0.3, 0.15
    z = np.geomspace(0.5, 400, 400)
    zb = 50 * nu / ustar
    log = ustar / 0.4 * np.log(z / 0.1)
    u = np.where(z >= zb, log, ustar / 0.4 * np.log(zb / 0.1) - ustar / 0.3 * np.log(zb / z))
    tau_p = np.zeros_like(z)
    assert "no log region" in an.profile_roughness(z, u, tau_p, ustar, 1.0).reason
    f = an.profile_roughness(z, u, tau_p, ustar, 1.0, nu=nu)
    assert f.ok and f["z0"] == pytest.approx(0.1, rel=1e-10)


def test_no_log_region_gives_no_roughness():
    """A linear (viscous) profile is no log law: NaN, and the reason names the slope."""
    z = np.linspace(1, 100, 200)
    f = an.log_layer_fit(z, 0.05 * z, 0.2, 5.0, 50.0)
    assert not f.ok and "no log region" in f.reason and math.isnan(f["z0"])
    grains_everywhere = an.profile_roughness(z, 0.05 * z, np.full_like(z, 0.5), 0.2, 1.0)
    assert not grains_everywhere.ok and "top of the column" in grains_everywhere.reason


def test_focal_point_of_synthetic_roughness():
    """z0 from Eq. 47 with U_f = 3.5 √(gd), H_f = 12 d at 6 shear velocities: the fit
    returns them to round-off."""
    us = np.linspace(1.5, 4.0, 6)
    z0 = 12.0 * np.exp(-0.4 * 3.5 / us)
    f = an.focal_point(us, z0)
    assert f.ok and f["velocity"] == pytest.approx(3.5, rel=1e-10) and f["height"] == pytest.approx(12.0, rel=1e-10)


def test_bed_load_roughness_has_no_focal_point():
    """z0 constant within noise (bed load, Fig. 11 at s = 2): "no focal point"."""
    us = np.linspace(0.3, 0.7, 6)
    z0 = 0.05 * (1 + RNG.normal(0, 0.05, 6))
    f = an.focal_point(us, z0)
    assert not f.ok and f.reason.startswith("no focal point") and math.isnan(f["velocity"])
    assert not an.focal_point([0.3, 0.4], [0.1, 0.2]).ok


def test_velocity_profiles_crossing_at_the_focal_point():
    """u = U_f + (u_*/κ) ln(z/H_f) for three u_* (Eq. 47's assumption): they cross at H_f = 10 d, u = 4."""
    z = np.linspace(1.0, 100.0, 991)
    us = np.array([1.0, 1.5, 2.0])
    U = np.array([4.0 + u / 0.4 * np.log(z / 10.0) for u in us])
    f = an.profile_crossing(z, U, us)
    assert f.ok and f["height"] == pytest.approx(10.0, abs=0.1) and f["velocity"] == pytest.approx(4.0, abs=0.05)


@pytest.mark.parametrize("case", ["proportional", "parallel", "two profiles"])
def test_profiles_without_a_focal_point_do_not_cross(case):
    """Profiles that scale with u_* (the undisturbed flow of bed load, Eq. 38's assumption:
    u = (u_*/κ) ln(z/z0) with one z0) have the relative spread of u_* at every height, the
    low heights where every u is small included; parallel ones never meet; two profiles
    always meet somewhere and are no test."""
    z = np.geomspace(0.1, 100.0, 500)
    us = np.array([0.4, 0.5, 0.6, 0.7])
    if case == "proportional":
        U = np.array([u / 0.4 * np.log(z / 0.05) for u in us])
    elif case == "parallel":
        U = np.array([np.log(z / 0.05) + c for c in (0.0, 1.0, 2.0, 3.0)])
    else:
        us = us[:2]
        U = np.array([4.0 + u / 0.4 * np.log(z / 10.0) for u in us])
    f = an.profile_crossing(z, U, us, zmin=0.1)
    assert not f.ok and math.isnan(f["height"])
    assert ("do not cross" if case != "two profiles" else "needs 3") in f.reason


def test_profiles_that_meet_only_inside_the_transport_layer_are_no_focal_point():
    """Profiles that converge to one velocity at z = 0.7 d (inside a 1 d bed-load layer) and are
    proportional to u_* above 1 d: searched from the height of maximum transport (1 d) up,
    no crossing."""
    z = np.geomspace(0.2, 100.0, 600)
    us = np.array([0.4, 0.5, 0.6, 0.7])
    log = np.array([u / 0.4 * np.log(np.maximum(z, 1.0) / 0.05) for u in us])
    inside = np.array([0.3 + (l - 0.3) * np.clip((z - 0.7) / 0.3, 0, 1) for l in log])   # all 0.3 at z <= 0.7
    assert an.profile_crossing(z, inside, us, zmin=0.2).ok                               # from 0.2 d: "crossing"
    f = an.profile_crossing(z, inside, us, zmin=1.0)
    assert not f.ok and "do not cross" in f.reason


def test_flux_linearity_of_a_line_and_of_a_known_bend():
    """y = q/√Θ exactly linear: no slope change and the zero at Θ_d; y = 1 + 2(Θ−c) + 3(Θ−c)²
    (c the centre of the range): the slope changes by 2·3·ΔΘ/2 = 3ΔΘ, to round-off."""
    th = np.linspace(0.25, 0.5, 6)
    f = an.flux_linearity(th, np.sqrt(th) * 2.0 * (th - 0.12), None, 1.5)
    assert f["slope_change"] == pytest.approx(0.0, abs=1e-10) and f["zero"] == pytest.approx(0.12, rel=1e-10)
    c = 0.375
    y = 1.0 + 2.0 * (th - c) + 3.0 * (th - c) ** 2
    g = an.flux_linearity(th, y, None, 1.0)
    assert g["slope_change"] == pytest.approx(3.0 * 0.25, rel=1e-9)
    few = an.flux_linearity(th[:3], y[:3], None, 1.0)
    assert not few.ok and "needs 4" in few.reason


def test_eq40_with_the_papers_values_bends_q_over_sqrt_theta_by_a_tenth():
    """Eq. 40 (Θ_d = 0.12, μ_s/μ_d = 6) over Θ = 0.25-0.5: q/√Θ is nearly linear, its slope
    rises by 9.5% across the range (the band of the water linearity row), the line's zero is
    at 0.141 (above Θ_d: Eq. 41 is Eq. 40's large-Θ form) and the local exponent β is 1.66,
    not 3/2 (the issue's 1.68 on 0.2-0.5)."""
    th = np.array([0.25, 0.3, 0.35, 0.4, 0.45, 0.5])
    q = an.bed_load_flux(th, 0.12, 1.0, 6.0, 0.57)
    f = an.flux_linearity(th, q, None, 1.5)
    assert f["slope_change"] == pytest.approx(0.095, abs=0.002) and f["zero"] == pytest.approx(0.141, abs=0.002)
    assert an.flux_exponent(th, q, None, 0.12, min_ratio=2.0)["exponent"] == pytest.approx(1.66, abs=0.01)


def test_flux_law_with_a_free_zero_finds_the_zero_of_a_convex_flux():
    """q = 3 Θ^0.3 (Θ − 0.004) from Θ = 0.01 (convex, as our air flux): the joint fit gives
    Θ_d = 0.004 and β = 1.3 back; the line through the four lowest runs puts the zero at 0.0059."""
    th = np.array([0.01, 0.015, 0.02, 0.03, 0.05, 0.1, 0.2, 0.3, 0.5])
    q = 3.0 * th**0.3 * (th - 0.004)
    f = an.fit_flux_law(th, q, 0.02 * q)
    assert f.ok and f["shields_threshold"] == pytest.approx(0.004, rel=1e-3) and f["exponent"] == pytest.approx(1.3)
    lowest = an.dynamic_threshold(th[:4], q[:4], 0.02 * q[:4])
    assert lowest["shields_threshold"] == pytest.approx(0.0059, abs=1e-4)


def test_flux_law_fit_of_eq40_and_of_too_few_runs():
    """Eq. 40 with the paper's values over Θ = 0.14-0.5: a zero within 1% of 0.12; three runs: refused."""
    th = np.array([0.14, 0.16, 0.2, 0.25, 0.3, 0.4, 0.5])
    q = an.bed_load_flux(th, 0.12, 1.0, 6.0, 0.57)
    assert an.fit_flux_law(th, q, 0.01 * q)["shields_threshold"] == pytest.approx(0.12, rel=0.01)
    f = an.fit_flux_law(th[:3], q[:3])
    assert not f.ok and "needs at least 4" in f.reason


def test_vertical_energy_of_the_moving_grains_only():
    """30 grains at u = 2 with w = ±1.5, 70 at rest with w = ±0.1 (above √(gd)/2 only the first):
    ⟨w²⟩ = 2.25 over the moving grains; over every grain it would be 0.68."""
    rng = np.random.default_rng(1)
    ns = 40
    vx = np.zeros((ns, 100))
    vx[:, :30] = 2.0
    vz = rng.choice([-1.0, 1.0], (ns, 100)) * np.where(np.arange(100) < 30, 1.5, 0.1)
    w2, err, moving = an.moving_vertical_energy(np.arange(ns) * 5.0, vx, vz)
    assert w2 == pytest.approx(2.25, rel=1e-12) and moving == 30.0 and err == pytest.approx(0.0, abs=1e-12)
    assert all(math.isnan(v) for v in an.moving_vertical_energy(np.arange(3.0), np.zeros((3, 5)), np.ones((3, 5)))[:2])


# ---- rescaled profiles -----------------------------------------------------------

def test_profile_selection_and_rescaling():
    th = np.array([0.13, 0.2, 0.3, 0.48, np.nan])
    assert an.select_by_ratio(th, 0.12, [1.0, 1.5, 2.0, 2.0]) == [0, 2, 3]   # √(Θ/Θ_d) = 1.04, 1.29, 1.58, 2.0
    assert an.select_by_ratio(th, 0.12, [1.6, 1.3]) == [2, 1]
    np.testing.assert_allclose(an.stress_over_threshold([0.12, 0.24], 0.12), [1.0, 2.0])
    assert an.velocity_over_threshold(0.5, 2000.0, 0.004) == pytest.approx(0.5 / math.sqrt(0.004 * 1999))


def test_threshold_height_where_the_stress_reaches_threshold():
    z = np.linspace(-2, 30, 321)
    tau = 0.004 * (1 + 0.5 * np.tanh((z - 10.0) / 3.0))       # tau_d reached at z = 10 d
    assert an.threshold_height(z, tau, 0.004) == pytest.approx(10.0, abs=1e-2)
    assert math.isnan(an.threshold_height(z, np.full_like(z, 0.002), 0.004))


def test_velocity_at_the_maximum_of_the_flux():
    zg = np.linspace(0, 5, 51)
    zm, um = an.velocity_at_max_transport(zg, np.exp(-(zg - 1.0) ** 2), zg, 2.0 * zg)
    assert zm == pytest.approx(1.0) and um == pytest.approx(2.0)
    assert all(math.isnan(v) for v in an.velocity_at_max_transport(zg, np.zeros(51), zg, zg))


# ---- exchange time ---------------------------------------------------------------

def test_exponential_decay_gives_its_exchange_time():
    t = np.arange(0, 300, 5.0)
    n = (0.3 - 0.06) * np.exp(-t / 70.0) + 0.06
    f = an.exchange_fit(t, n)
    assert f.ok
    assert f["exchange_time"] == pytest.approx(70.0, rel=1e-6) and f["ratio"] == pytest.approx(0.2, rel=1e-6)


def test_exchange_time_from_grains_that_stop_at_a_known_rate():
    """400 grains moving at 1 √(gd) stop with rate 1/60 per unit time and restart with rate
    1/240 (n_∞/n_0 = 60/300 = 0.2, relaxation time 1/(1/60 + 1/240) = 48): the averaged n_t
    of Eq. 53 relaxes with T_ex = 48 within 10% (sampling noise of 400 grains)."""
    rng = np.random.default_rng(4)
    dt, steps, N = 1.0, 2000, 400
    moving = rng.random(N) < 0.2
    u = np.empty((steps, N))
    for k in range(steps):
        u[k] = moving
        r = rng.random(N)
        moving = np.where(moving, r >= dt / 60.0, r < dt / 240.0)
    f = an.exchange_time(np.arange(steps)[::5] * dt, u[::5], area=100.0, max_lag=250.0)
    assert f.ok, f.reason
    assert f["exchange_time"] == pytest.approx(48.0, rel=0.1)
    assert f["ratio"] == pytest.approx(0.2, abs=0.03)


@pytest.mark.parametrize("record,measured", [(1000.0, True), (300.0, False)])
def test_exchange_time_is_measured_only_on_a_record_of_ten_decay_times(record, measured):
    """Grains stopping with rate 0.7/70 and restarting with 0.3/70 (T_ex = 70, n_∞/n_0 = 0.3, the
    synthetic store's chain): a record of 1000 (14 T_ex) gives 70 back within 15%; one of 300
    (4 T_ex, the quick campaign's 50-65 was less) is flagged too short."""
    rng = np.random.default_rng(8)
    dt, N, T, r = 1.0, 600, 70.0, 0.3
    steps = int(record / dt)
    moving = rng.random(N) < 0.5
    u = np.empty((steps, N))
    for k in range(steps):
        u[k] = np.where(moving, 1.5, 0.0)
        x = rng.random(N)
        moving = np.where(moving, x >= (1 - r) / T * dt, x < r / T * dt)
    f = an.exchange_time(np.arange(steps) * dt, u, area=100.0)
    assert f.ok is measured
    if measured:
        assert f["exchange_time"] == pytest.approx(T, rel=0.15)
    else:
        assert f.reason.startswith("too short") and "needs 10" in f.reason


def test_degenerate_exchange_decays():
    t = np.arange(0, 100, 5.0)
    assert "ensemble of Eq. 53 is empty" in an.exchange_fit(t, np.zeros_like(t)).reason
    assert "needs 4" in an.exchange_fit(t[:3], [1.0, 0.5, 0.2]).reason
    slow = an.exchange_fit(t, 0.3 * np.exp(-t / 1000.0))
    assert "not resolved" in slow.reason
    one = np.zeros((20, 50))
    one[:, 0] = 1.0                                     # one moving grain
    f = an.exchange_time(t, one, area=10.0)
    assert not f.ok and "fewer than" in f.reason and math.isnan(f["exchange_time"])


def test_saturation_time_of_the_bed_load_model():
    """Eq. 51 at s = 2, μ_d = 1, μ_s = 6: u_d = √(4·6·1/1.5) = 4, T_sat = √6·4/(1.5·4) = 1.633."""
    assert an.threshold_velocity(6.0, 2.0) == pytest.approx(4.0)
    assert an.saturation_time(1.0, 6.0, 2.0) == pytest.approx(math.sqrt(6) * 4 / 6.0, rel=1e-12)


# ---- Fig. 6: the trend of the threshold with the density ratio ---------------------

def _threshold_curves(s, td, te):
    s, td, te = (np.asarray(v, float) for v in (s, td, te))
    up = td > 2 * te
    return {"density_ratio": s, "threshold": td, "threshold_err": te, "trend": an.power_law_fit(s[up], td[up], te[up])}


def test_threshold_endpoints_give_the_papers_exponent_from_its_two_values():
    """0.12 at s = 2 and 0.004 at 2000 (Sec. III.B): a = ln(1/30)/ln(1000) = -0.4924, whatever
    Θ_d does between (0.11 at s = 20: not a power law, which the note's local exponents show);
    the error is the two relative errors (5%, 10%) in quadrature over ln(1000)."""
    from sedtrans import paper
    ends = paper.threshold_endpoints(_threshold_curves([2, 20, 2000], [0.12, 0.11, 0.004], [0.006, 0.005, 0.0004]))
    assert ends["exponent"] == pytest.approx(math.log(0.004 / 0.12) / math.log(1000), rel=1e-12)
    assert ends["exponent"] == pytest.approx(-0.4924, abs=1e-4)
    assert ends["error"] == pytest.approx(math.hypot(0.05, 0.1) / math.log(1000), rel=1e-12)
    assert "between neighbouring s: 2-20: -0.04, 20-2000: -0.72" in ends["note"] and ends["reason"] == ""


@pytest.mark.parametrize("s,td,te,missing", [([2, 20], [0.12, 0.07], [0.01, 0.004], "2000"),
                                             ([2, 2000], [0.12, 2.7e-18], [0.01, 0.0025], "2000"),
                                             ([2, 2000], [0.084, 0.004], [0.1, 0.0005], "2")])
def test_threshold_endpoints_need_both_ends_above_twice_their_error(s, td, te, missing):
    from sedtrans import paper
    ends = paper.threshold_endpoints(_threshold_curves(s, td, te))
    assert math.isnan(ends["exponent"]) and math.isnan(ends["error"])
    assert ends["reason"] == f"needs Theta_d at s = 2 and 2000, each above 2 sigma: not at s = {missing}"


def _walk(shields, grains):
    from sedtrans.results import SweepTable
    n = len(shields)
    return SweepTable(Path("walk"), {"shields": np.asarray(shields, float), "n": np.asarray(grains, float) / 1000.0,
                                     "length": np.full(n, 1000.0), "width": np.ones(n),
                                     "transport": np.asarray(grains, float) >= 1.0}, {})


@pytest.mark.parametrize("shields,grains,bracket", [
    ([0.047, 0.058, 0.068, 0.078, 0.12], [0, 0, 0.1, 12.8, 60], (0.068, 0.078)),
    ([0.12, 0.13, 0.14, 0.2], [0, 3.0, 0.2, 40], (0.12, 0.13)),     # a second bed stopping at 0.14 does not count
    ([0.14, 0.2], [18, 40], (math.nan, 0.14)),
    ([0.05, 0.1], [0, 0.5], (0.1, math.nan))])
def test_walk_bracket_is_the_highest_stopped_run_below_the_lowest_moving_one(shields, grains, bracket):
    from sedtrans import paper
    got = paper.walk_bracket(_walk(shields, grains))
    assert got == pytest.approx(bracket, nan_ok=True)


def test_walk_bracket_text_names_the_lowest_moving_run_and_its_grains():
    from sedtrans import paper
    assert paper.walk_bracket_text(_walk([0.068, 0.078, 0.12], [0.1, 12.8, 60])) == (
        "the moving branch transports down to Theta = 0.078 (12.8 moving grains in the box) and stops at 0.068 (0.1)")
    assert paper.walk_bracket_text(_walk([0.05], [0.2])) == "no run of the moving branch transports"


def _flux_table(shields, q):
    from sedtrans.results import SweepTable
    th, q = np.asarray(shields, float), np.asarray(q, float)
    return SweepTable(Path("flux"), {"shields": th, "q_sat": q, "q_sat_err": 0.01 * q,
                                     "transport": np.ones(len(th), bool)}, {})


def test_a_convex_flux_without_a_threshold_gives_none():
    """q_sat = 5 Θ^1.6 (no zero above 0; the full store's s = 1000 runs grow so, 0.011-0.3):
    the flux law's free zero goes to its bound, and is refused as a threshold."""
    from sedtrans import paper
    th = paper.threshold(_flux_table([0.011, 0.017, 0.1, 0.3], 5.0 * np.array([0.011, 0.017, 0.1, 0.3]) ** 1.6),
                         1000.0)
    assert not th.ok and "is within 2 sigma of 0: the runs do not fix it" in th.reason


def test_a_linear_flux_above_its_threshold_gives_it_back():
    """q_sat = 2.5 (Θ − 0.004) (Eq. 46's form) on Θ = 0.005-0.3 with 1% errors: Θ_d = 0.004."""
    from sedtrans import paper
    shields = np.array([0.005, 0.007, 0.01, 0.02, 0.05, 0.1, 0.3])
    th = paper.threshold(_flux_table(shields, 2.5 * (shields - 0.004)), 2000.0)
    assert th.ok and th["shields_threshold"] == pytest.approx(0.004, rel=1e-3)


def test_threshold_scale_is_the_fit_when_it_measures_else_the_middle_of_the_walks_stop():
    from sedtrans import paper
    walk = _walk([0.0067, 0.0084, 0.011, 0.017, 0.1], [0.01, 0.99, 7.3, 18, 150])
    good = an.Fit("f", {"shields_threshold": 0.0078}, {"shields_threshold": 0.0005}, 4)
    assert paper.threshold_scale(walk, good) == (0.0078, "")
    bad = an.failed_fit("f", ("shields_threshold",), 4, "the fitted zero 1.5e-20 +- 0.0035 is within 2 sigma of 0")
    scale, note = paper.threshold_scale(walk, bad)
    assert scale == pytest.approx(0.5 * (0.0084 + 0.011)) and "the middle of where the moving branch stops" in note
    assert math.isnan(paper.threshold_scale(_walk([0.011, 0.1], [7.3, 150]), bad)[0])
