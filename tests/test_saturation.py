"""sedtrans.saturation: the flux's relaxation after a step in Θ, fitted from repeated steps,
and the bed-load model's saturation time (Eqs. 50-51)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import curve_fit

from sedtrans import analysis, forcing, saturation

CD_INF, RU_C = 0.5, 24.0  # the paper's (Eq. 4), given explicitly: no solver library needed


def _ar1(rng, n: int, dt: float, corr_time: float, amplitude: float) -> np.ndarray:
    """Red noise of standard deviation ``amplitude`` and correlation time ``corr_time``:
    like a small box's flux record, whose successive points are far from independent."""
    a = math.exp(-dt / corr_time)
    x = np.empty(n)
    x[0] = rng.normal()
    for i in range(1, n):
        x[i] = a * x[i - 1] + math.sqrt(1 - a * a) * rng.normal()
    return amplitude * x


def _steps(rng, k, t_sat, q_0, q_inf, noise=0.04, corr_time=2.0, dt=0.2, before=10.0, after=40.0, delay=0.0):
    lag = np.arange(-round(before / dt), round(after / dt) + 1) * dt
    rows = [saturation.relaxation(lag, q_0, q_inf, t_sat, delay) + _ar1(rng, len(lag), dt, corr_time, noise)
            for _ in range(k)]
    return lag, np.array(rows)


def test_relaxation_starts_at_q0_and_tends_to_q_inf():
    lag = np.array([-5.0, 0.0, 1.0, 2.0, 1e3])
    q = saturation.relaxation(lag, 0.1, 0.5, 3.0, delay=1.0)
    assert q[:3] == pytest.approx([0.1, 0.1, 0.1])
    assert q[3] == pytest.approx(0.5 - 0.4 * math.exp(-1 / 3))
    assert q[4] == pytest.approx(0.5)


def test_square_wave_is_a_table_whose_jumps_are_its_steps():
    spec = saturation.square_wave(0.2, 0.4, 30.0, 2, start=40.0)
    assert forcing.parse(spec, 0.4)[0] == "table"
    assert saturation.schedule_steps(spec, 0.4) == [(40.0, 0.4, 0.2), (70.0, 0.2, 0.4),
                                                    (100.0, 0.4, 0.2), (130.0, 0.2, 0.4)]


@pytest.mark.parametrize("spec", ["step 20 0.5", "ramp 10 20 0.5", "periodic 10 0.5", ""])
def test_schedule_steps_of_other_forcings(spec):
    expected = [(20.0, 0.3, 0.5)] if spec.startswith("step") else []
    assert saturation.schedule_steps(spec, 0.3) == expected


def test_step_segments_cut_each_step_on_the_record_grid_and_drop_windows_off_the_record():
    t = np.arange(0, 100, 0.5)
    q = t.copy()
    lag, seg, kept = saturation.step_segments(t, q, [2.0, 30.1, 60.0, 95.0], before=5.0, after=10.0)
    assert lag[0] == pytest.approx(-5.0) and lag[-1] == pytest.approx(10.0) and len(lag) == 31
    assert seg.shape == (2, 31) and kept == [30.1, 60.0]   # 2.0 and 95.0 leave the record
    assert seg[0, 10] == pytest.approx(30.0)           # 30.1 placed at the nearest record
    assert seg[1] == pytest.approx(60.0 + lag)


@pytest.mark.parametrize("q_0, q_inf", [(0.1, 0.5), (0.5, 0.1)], ids=["up", "down"])
def test_fit_recovers_a_noiseless_relaxation(q_0, q_inf):
    lag = np.arange(-50, 400) * 0.1
    rows = np.array([saturation.relaxation(lag, q_0, q_inf, 2.5) * (1 + 0.01 * i) for i in range(4)])
    f = saturation.fit_relaxation(lag, rows)
    assert f.ok, f.reason
    assert f["t_sat"] == pytest.approx(2.5, rel=1e-4)
    assert f["q_0"] == pytest.approx(q_0 * 1.015, rel=1e-4) and f["q_inf"] == pytest.approx(q_inf * 1.015, rel=1e-4)
    assert f.n_points == f.extra["repetitions"] == 4


def test_fit_with_delay_recovers_the_delay():
    lag = np.arange(-50, 400) * 0.1
    rows = np.array([saturation.relaxation(lag, 0.1, 0.5, 2.5, delay=1.5) + 0.001 * i for i in range(3)])
    f = saturation.fit_relaxation(lag, rows, with_delay=True)
    assert f["delay"] == pytest.approx(1.5, abs=0.01) and f["t_sat"] == pytest.approx(2.5, rel=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("q_0, q_inf", [(0.1, 0.5), (0.5, 0.1)], ids=["up", "down"])
def test_the_jackknife_error_covers_the_true_saturation_time_in_about_95_percent_of_cases(q_0, q_inf):
    """Red noise (correlation time comparable to T_sat) on 10 repetitions: T_sat within 2σ of
    the truth in 88-99% of 200 synthetic campaigns (for a t distribution with 9 degrees of
    freedom, 92%).  The fit's own covariance, treating the residuals as independent, covers
    it in under 70% (about a third): the reason for the jackknife."""
    rng = np.random.default_rng(20261222)
    hits, naive, rel = 0, 0, []
    for _ in range(200):
        lag, rows = _steps(rng, 10, 3.0, q_0, q_inf)
        f = saturation.fit_relaxation(lag, rows)
        hits += abs(f["t_sat"] - 3.0) < 2 * f.error("t_sat")
        rel.append(f.error("t_sat") / 3.0)
        p, cov = curve_fit(lambda x, a, b, t: saturation.relaxation(x, a, b, t), lag, rows.mean(axis=0),
                           p0=[q_0, q_inf, 3.0])
        naive += abs(p[2] - 3.0) < 2 * math.sqrt(cov[2, 2])
    assert 0.88 <= hits / 200 <= 0.99
    assert naive / 200 < 0.7
    assert 0.02 < np.median(rel) < 0.3       # a measurement, not a bound


def test_too_few_repetitions_give_no_error_and_say_so():
    lag, rows = _steps(np.random.default_rng(1), 2, 3.0, 0.1, 0.5)
    f = saturation.fit_relaxation(lag, rows)
    assert math.isnan(f["t_sat"]) and "2 repetition(s)" in f.reason


def test_a_flat_mean_is_no_step():
    f = saturation.fit_relaxation(np.arange(-10, 40) * 0.5, np.full((4, 50), 0.3))
    assert math.isnan(f["t_sat"]) and "flat" in f.reason


def test_noise_far_above_the_step_is_flagged():
    lag, rows = _steps(np.random.default_rng(3), 4, 3.0, 0.1, 0.15, noise=0.2, corr_time=5.0)
    f = saturation.fit_relaxation(lag, rows)
    assert not f.ok and ("poorly constrained" in f.reason or "not resolved" in f.reason
                         or "no step resolved" in f.reason), f


def test_a_window_shorter_than_the_relaxation_is_flagged():
    lag, rows = _steps(np.random.default_rng(4), 5, 20.0, 0.1, 0.5, noise=0.005, after=30.0)
    f = saturation.fit_relaxation(lag, rows)
    assert "not relaxed within the window" in f.reason


def test_model_saturation_time_is_eq51_and_with_eq36_loses_mu_s():
    mu_d, mu_s, s = 1.05, 3.2, 2.0
    ud = analysis.threshold_velocity(mu_s, s, CD_INF)
    t, err = saturation.model_saturation_time(mu_s / mu_d, ud, s, CD_INF, mu_ratio_err=0.6, threshold_velocity_err=0.1)
    assert t == pytest.approx(analysis.saturation_time(mu_d, mu_s, s, CD_INF))
    assert t == pytest.approx(s / math.sqrt(3 * CD_INF * mu_d * (s - 1)))
    assert err == pytest.approx(t * math.hypot(0.3 / (mu_s / mu_d), 0.1 / ud))


def test_drag_law_saturation_time_tends_to_eq51_at_large_reynolds_number():
    t = saturation.drag_law_saturation_time(1.0, 2.0, 1e12, CD_INF, RU_C)
    assert t == pytest.approx(analysis.saturation_time(1.0, 6.0, 2.0, CD_INF), rel=1e-4)


def test_drag_law_slip_balances_the_friction_at_its_own_reynolds_number():
    mu_d, s, re = 1.05, 2.0, 10.0
    v = saturation.slip_velocity(mu_d, s, re, CD_INF, RU_C)
    ru = v * re / math.sqrt(s - 1)                     # R_u = v d/ν with ν of Eq. 28
    cd = (math.sqrt(CD_INF) + math.sqrt(RU_C / ru)) ** 2
    assert cd * v * v == pytest.approx(4 / 3 * mu_d * (s - 1))
    assert saturation.drag_law_saturation_time(mu_d, s, re, CD_INF, RU_C) < analysis.saturation_time(
        mu_d, 6 * mu_d, s, CD_INF) / 2                 # viscous drag relaxes the grains faster


@pytest.mark.parametrize("ustar_from, ustar_to", [(0.45, 0.63), (14.1, 10.0)], ids=["up", "down"])
def test_spin_up_time_of_a_log_profile_is_its_closed_form(ustar_from, ustar_to):
    kappa, z0, height = 0.4, 0.1, 1000.0
    z = np.geomspace(z0, height, 20001)
    u = lambda us: us / kappa * np.log(z / z0)  # noqa: E731
    t = saturation.spin_up_time(z, np.zeros_like(z), u(ustar_from), u(ustar_to), ustar_from, ustar_to)
    closed = ((height * (math.log(height / z0) - 1) + z0) / (kappa * (ustar_from + ustar_to)))
    assert t == pytest.approx(closed, rel=1e-6)


def test_spin_up_time_leaves_out_the_grains_share_of_the_volume():
    z = np.linspace(0, 10, 11)
    phi = np.where(z < 5, 0.6, 0.0)
    t = saturation.spin_up_time(z, phi, np.zeros(11), np.ones(11), 0.0, 1.0)
    assert t == pytest.approx(4 * 0.4 + 0.5 * (0.4 + 1.0) + 5 * 1.0)   # trapezoids of (1 - phi) du
