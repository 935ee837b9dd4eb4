"""The column with the fluid's inertia (Eq. 7, rans_column_unsteady.h) on its own, through
build/librans_column.so: the laminar start-up against its series solution, the order in the
fluid time step, the turbulent spin-up to the steady profile, a frozen bed, the momentum
budget of every step on both sides, the steady limit and restarts."""
from __future__ import annotations

import numpy as np
import pytest

from sedtrans.column import Column, ColumnError, ColumnGrid, ColumnParams, drag_linearised, static_bed_profile
from sedtrans.unsteady import UnsteadyColumn, laminar_startup

# ---------------------------------------------------------------------------
# laminar start-up: u_t = nu u_zz, u(0) = 0, rho nu u_z(H) = rho u_*^2, from rest

# kappa = 1e-100 makes l^2 |du/dz| ~ 1e-200 of nu (l <= kappa z, Eq. 20): laminar to round-off
LAMINAR = ColumnParams(rho=1.0, nu=1.0, ustar=1.0, kappa=1e-100)
LAMINAR_T = 0.1  # H^2/nu: the slowest mode has decayed to exp(-(pi/2)^2 0.1) = 0.78


def _laminar(cells, steps):
    col = UnsteadyColumn(LAMINAR, ColumnGrid(0.0, 1.0, 1.0 / cells, 1.0, 1.0))
    prof = col.advance(LAMINAR_T, steps)
    return prof.z, prof.u


def _order(sizes, errors):
    return np.polyfit(np.log(sizes), np.log(errors), 1)[0]


def test_laminar_startup_error_is_second_order_in_the_grid():
    """Against the series advanced by backward Euler exactly in space (laminar_startup with
    dt), what is left is the finite volumes' error: measured 3.6e-4, 9.1e-5, 2.3e-5 of
    u(H) ~ 0.35 at 25, 50, 100 cells (order 2.00)."""
    errors = []
    for cells in (25, 50, 100):
        z, u = _laminar(cells, 20)
        errors.append(np.abs(u - laminar_startup(z, LAMINAR_T, 1.0, 1.0, 1.0, dt=LAMINAR_T / 20)).max())
    assert _order(1.0 / np.array([25, 50, 100]), errors) == pytest.approx(2.0, abs=0.05)
    assert errors[-1] < 3e-5


def test_laminar_startup_error_is_first_order_in_the_fluid_time_step():
    """Against the exact series on 400 cells (spatial error 1.4e-6): measured 4.45e-3,
    2.23e-3, 1.12e-3, 5.60e-4 at 10, 20, 40, 80 steps (order 1.00, backward Euler)."""
    steps = np.array([10, 20, 40, 80])
    errors = []
    for n in steps:
        z, u = _laminar(400, n)
        errors.append(np.abs(u - laminar_startup(z, LAMINAR_T, 1.0, 1.0, 1.0)).max())
    assert _order(LAMINAR_T / steps, errors) == pytest.approx(1.0, abs=0.02)


def test_laminar_startup_error_is_the_backward_euler_error_of_the_series():
    """The column's error against the exact series is the time-stepping error that the
    series itself predicts for backward Euler, to the spatial error (1.4e-6 on 400 cells,
    0.06% of the 2.2e-3 at 20 steps; measured ratio 1.0006)."""
    z, u = _laminar(400, 20)
    exact = laminar_startup(z, LAMINAR_T, 1.0, 1.0, 1.0)
    euler = laminar_startup(z, LAMINAR_T, 1.0, 1.0, 1.0, dt=LAMINAR_T / 20)
    assert np.abs(u - exact).max() / np.abs(euler - exact).max() == pytest.approx(1.0, abs=2e-3)
    assert np.abs(u - euler).max() < 2e-6


# ---------------------------------------------------------------------------
# turbulent spin-up of a clear fluid over a smooth wall (wall units: nu = u_* = rho = 1)

WALL = ColumnParams(rho=1.0, nu=1.0, ustar=1.0)
WALL_GRID = ColumnGrid(0.0, 250.0, 0.05, 2.0, 1.03)


def _relative_max(u, ref):
    return np.abs(u - ref).max() / np.abs(ref).max()


@pytest.fixture(scope="module")
def spin_up():
    """Steps of dt = 25 nu/u_*^2 from rest, until the profile is within 1e-9 of the steady one."""
    steady = Column(WALL, WALL_GRID).solve()
    col = UnsteadyColumn(WALL, WALL_GRID)
    errors, deficit = [], []
    while not errors or errors[-1] > 1e-9:
        prof = col.step(25.0)
        errors.append(_relative_max(prof.u, steady.u))
        deficit.append(np.trapezoid(steady.u - prof.u, prof.z))
        assert len(errors) < 5000
    return steady, col, np.array(errors), np.array(deficit)


def test_turbulent_spin_up_reaches_the_steady_profile(spin_up):
    """From rest to today's steady solve (Eqs. 15-20) to 1e-6 in the relative max norm
    max|u - u_steady|/max u_steady, and on to 1e-9 (the steady solve's own fixed-point
    tolerance): the unsteady column's fixed point is the steady one.  Measured: 1e-6 after
    1259 steps (t = 3.1e4 nu/u_*^2), 1e-9 after 1865."""
    steady, col, errors, _ = spin_up
    assert errors[-1] <= 1e-9
    assert np.argmax(errors < 1e-6) < 1500
    prof = col.profile()
    np.testing.assert_allclose(prof.ell, steady.ell, rtol=0, atol=1e-8 * steady.ell.max())
    np.testing.assert_allclose(prof.tau_f, steady.tau_f, rtol=0, atol=1e-8)


def test_turbulent_spin_up_ends_at_the_rate_wall_friction_drains_a_velocity_excess(spin_up):
    """The slowest mode is a velocity offset over the whole column, which only the wall
    stress removes: with the steady family M(tau) = int u dz (dM/dtau = H u(H)/(2 rho u_*^2)
    for a log profile, from two steady solves), d(dM)/dt = -d tau_w gives the e-folding time
    H u(H)/(2 u_*^2) = 2360 nu/u_*^2, where the other modes relax by eddy diffusion
    (K = 2 kappa u_* z about the log profile: the first Neumann mode in ~0.14 H/(kappa u_*)
    = 85): the spin-up's tail is set by the wall.  Measured 2218: the quasi-steady estimate
    ignores the linear stress profile of a layer accelerating uniformly (-6% at H = 250
    and 1000 nu/u_*)."""
    steady, _, errors, deficit = spin_up
    t = 25.0 * np.arange(1, len(errors) + 1)
    tail = (errors < 1e-4) & (errors > 1e-8)
    efold = -1.0 / np.polyfit(t[tail], np.log(deficit[tail]), 1)[0]
    eps = 1e-4
    family = [np.trapezoid(Column(ColumnParams(rho=1.0, nu=1.0, ustar=np.sqrt(1 + s)), WALL_GRID).solve().u,
                           steady.z) for s in (-eps, eps)]
    dM_dtau = (family[1] - family[0]) / (2 * eps)
    assert dM_dtau == pytest.approx(250.0 * steady.u[-1] / 2, rel=1e-3)
    assert efold == pytest.approx(dM_dtau, rel=0.1)


def test_steady_solve_is_the_limit_of_an_infinite_time_step():
    """A step of dt = infinity is the steady solve bit for bit; one step of a long dt from
    rest misses it by a part ~ 1/dt (the inertia term), so 10x longer is 10x closer."""
    steady = Column(WALL, WALL_GRID).solve()
    col = UnsteadyColumn(WALL, WALL_GRID)
    prof = col.step(np.inf)
    assert np.array_equal(prof.u, steady.u) and np.array_equal(prof.tau_f, steady.tau_f)
    assert col.step_dt == 0.0 and col.momentum_budget()["inertia"] == 0.0
    misses = [_relative_max(UnsteadyColumn(WALL, WALL_GRID).step(dt).u, steady.u) for dt in (1e6, 1e7)]
    assert 1e-5 < misses[1] < 1e-3
    assert misses[0] / misses[1] == pytest.approx(10.0, rel=0.02)


@pytest.mark.parametrize("dt", [0.0, -1.0, np.nan])
def test_a_time_step_that_is_not_positive_is_an_error_naming_it(dt):
    col = UnsteadyColumn(WALL, WALL_GRID)
    with pytest.raises(ColumnError, match=r"dt = (0|-1|nan) is out of range: the fluid's time step must be > 0"):
        col.step(dt)


# ---------------------------------------------------------------------------
# grains: a frozen bed (and grains moving through it): the budget of every step

AREA = 200.0


def _grains(moving):
    """400 grains of d = 1 between z = 0.5 and 3.5 on 200 d^2 (tests/test_column.py's static
    bed), at rest, or with the upper ones moving (u^p = 0.5 (z - 2), w^p = 0.05)."""
    rng = np.random.default_rng(0)
    z = rng.uniform(0.5, 3.5, 400)
    r = np.full(400, 0.5)
    vx = np.where(moving & (z > 2.0), 0.5 * (z - 2.0), 0.0)
    return z, r, vx, np.where(vx > 0, 0.05, 0.0)


def _bed_params(archimedes=True):
    return ColumnParams(rho=1.0, nu=0.1, ustar=0.3, bed_average=1.0, archimedes=archimedes)


BED_GRID = ColumnGrid(1.0, 30.0, 0.02, 4.0, 1.05, 1.0)


def _sample(col, z, r, vx, vz):
    """Each grain's drag linearised at the current profile (what the fix samples), as the
    column's cell data; returns (beta_p, f_p), zero for grains centred below zlo."""
    inside = z > col.z[0]
    u = np.where(inside, col.fluid_on_grain(z, r)[0], 0.0)
    beta, force = drag_linearised(col.params, 2 * r, u, vx, 0.0, vz)
    beta, force = np.where(inside, beta, 0.0), np.where(inside, force, 0.0)
    col.add_grains(z, r, beta, force)
    col.end_sample(AREA)
    col.end_block(1.0)
    return beta, force


def _cell_mean(col, u, z):
    """The mean of u over the cell holding each height z."""
    k = np.clip(np.searchsorted(col.z, z, side="right") - 1, 0, col.cells - 1)
    return 0.5 * (u[k] + u[k + 1])


@pytest.mark.parametrize("archimedes", [True, False], ids=["archimedes", "no-archimedes"])
@pytest.mark.parametrize("moving", [False, True], ids=["frozen", "moving"])
def test_every_step_conserves_momentum_on_both_sides(archimedes, moving):
    """d/dt int rho_f (1 - phi) u dz = rho_f u_*^2 - tau^f(zlo) - sum f_p/A for each step of a
    spin-up from rest, with the drag re-linearised before every step: the fluid's momentum
    from the profiles and the cell volume fractions (numpy), the grains' forces grain by grain
    (each grain's drag as the column takes it, Eq. 8 linearised at the step's start and taken
    at its cell's mean velocity after the step; its Archimedes force by the fix's per-grain
    sphere integral), against the solver's own cell sums, over steps of 2 to 179 that take
    the spin-up from its start (all of rho_f u_*^2 goes into the fluid) to its end (into the
    grains and the bed).  Measured: both sides agree to 1.5e-13 rho_f u_*^2."""
    params = _bed_params(archimedes)
    z, r, vx, vz = _grains(moving)
    col = UnsteadyColumn(params, BED_GRID)
    T = params.rho * params.ustar**2
    h = np.diff(col.z)
    gains, drags = [], []
    for n in range(60):
        before = col.profile().u
        beta, force = _sample(col, z, r, vx, vz)
        dt = 2.0 + 3.0 * n  # the budget must not depend on the step
        prof = col.step(dt)
        phi, _, _ = col.cell_data()
        momentum = [np.sum(h * params.rho * (1 - phi) * 0.5 * (u[1:] + u[:-1])) for u in (before, prof.u)]
        gain = (momentum[1] - momentum[0]) / dt
        drag = np.sum(force + beta * (_cell_mean(col, prof.u, z) - _cell_mean(col, before, z))) / AREA
        arch = np.sum(col.archimedes_force(z, r)) / AREA
        assert gain == pytest.approx(T - prof.tau_f[0] - drag - arch, rel=0, abs=1e-12 * T)
        b = col.momentum_budget()
        assert b["inertia"] == pytest.approx(gain, rel=0, abs=1e-12 * T)
        assert b["drag"] == pytest.approx(drag, rel=0, abs=1e-12 * T)
        assert b["archimedes"] == pytest.approx(arch, rel=0, abs=1e-12 * T)
        assert b["loss"] == pytest.approx(b["drag"] + b["archimedes"] + b["inertia"], rel=0, abs=1e-12 * T)
        # tau^p is the grains' share only (Eq. 17): at zlo, tau^f + tau^p + the fluid's gain = T
        assert prof.tau_f[0] + prof.tau_p[0] + gain == pytest.approx(T, rel=0, abs=1e-12 * T)
        if not archimedes:
            assert arch == 0.0
        gains.append(gain / T)
        drags.append((drag + arch) / T)
    assert gains[0] > 0.99 and gains[-1] < 1e-3 and max(drags) > 0.9


def test_frozen_bed_spin_up_reaches_the_steady_static_bed_profile():
    """A spin-up over the frozen bed, its drag re-linearised at every step, ends at the
    steady column over the same grains with the drag made self-consistent
    (static_bed_profile) to 1e-6 in the relative max norm.  Measured: after 350 steps of 25
    (t = 8.75e3 in the units here, d = 1, nu = 0.1, u_* = 0.3), the tail e-folding in 620,
    near the wall-friction time of the clear fluid, H u(H)/(2 u_*^2) = 750."""
    params = _bed_params()
    z, r, vx, vz = _grains(False)
    steady = static_bed_profile(Column(params, BED_GRID), z, r, AREA)
    col = UnsteadyColumn(params, BED_GRID)
    for n in range(1000):
        _sample(col, z, r, vx, vz)
        prof = col.step(25.0)
        if _relative_max(prof.u, steady.u) < 1e-6:
            break
    assert _relative_max(prof.u, steady.u) < 1e-6 and n < 600
    assert prof.bed_mode and prof.lambda_b == pytest.approx(steady.lambda_b, rel=1e-6)


# ---------------------------------------------------------------------------
# restarts

def test_a_restart_mid_step_continues_bit_for_bit():
    """The state after a step carries its inertia (time step and start profile): a column
    set from it gives the same Archimedes forces and per-grain velocities, and continues
    with the same bits."""
    params = _bed_params()
    z, r, vx, vz = _grains(True)
    col = UnsteadyColumn(params, BED_GRID)
    for _ in range(5):
        _sample(col, z, r, vx, vz)
        col.step(10.0)
    copy = UnsteadyColumn(params, BED_GRID)
    copy.set_state(col.state())
    assert copy.step_dt == 10.0
    for a, b in zip(col.fluid_on_grain(z, r), copy.fluid_on_grain(z, r)):
        assert np.array_equal(a, b)
    assert copy.momentum_budget() == col.momentum_budget()
    for c in (col, copy):
        _sample(c, z, r, vx, vz)
        c.step(10.0)
    assert np.array_equal(col.profile().u, copy.profile().u)
    # a steady solve's state keeps the steady layout, which the steady column reads as before
    col.solve()
    assert col.state()[0] == 1.0 and col.step_dt == 0.0
