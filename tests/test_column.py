"""The column solver on its own (through build/librans_column.so): analytic
limits and the paper's validation cases, Sec. II.D.  Wall units: ν = u_* = ρ_f = 1,
so u⁺ = u and z⁺ = z."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sedtrans.column import (Column, ColumnError, ColumnGrid, ColumnParams, clear_fluid_profile,
                             drag_coefficient, drag_coefficients, drag_linearised, static_bed_profile)

KAPPA = ColumnParams.kappa   # the solver's default, the paper's 0.4
WALL = ColumnParams(rho=1.0, nu=1.0, ustar=1.0)
WALL_GRID = ColumnGrid(0.0, 2e4, 0.02, 2.0, 1.02)


@pytest.fixture(scope="module")
def wall_profiles():
    return {mix: clear_fluid_profile(ColumnParams(rho=1.0, nu=1.0, ustar=1.0, mixing=mix), WALL_GRID)
            for mix in ("differential", "vandriest")}


@pytest.mark.parametrize("mixing", ["differential", "vandriest"])
def test_viscous_sublayer_is_linear(wall_profiles, mixing):
    p = wall_profiles[mixing]
    m = (p.z > 0) & (p.z <= 1.0)
    # turbulent stress at z+ = 1 is l+^2 ~ 1e-4 of the total, so u+ = z+ to 1e-4
    np.testing.assert_allclose(p.u[m], p.z[m], rtol=1e-4)


@pytest.mark.parametrize("mixing", ["differential", "vandriest"])
def test_log_law_with_smooth_wall_roughness(wall_profiles, mixing):
    p = wall_profiles[mixing]
    m = (p.z > 300) & (p.z < 3000)
    slope = np.polyfit(np.log(p.z[m]), p.u[m], 1)[0]
    assert slope * KAPPA == pytest.approx(1.0, abs=0.02)       # u+ = ln(z/z0)/kappa
    z0 = np.exp(np.mean(np.log(p.z[m]) - KAPPA * p.u[m]))
    # Sec. II.D.1: z0 ~ 0.1 nu/u_* for a smooth wall (classical B = 5.2-5.5: z0+ = 0.11-0.12)
    assert 0.10 < z0 < 0.14


def test_differential_mixing_length_matches_van_driest(wall_profiles):
    """Fig. 1: Eq. 20 with R_c = 7 against Eq. 21 with R_vD = 26.  Measured: the
    largest difference is |u+| = 0.37 at z+ = 42 (2.5% of u+ there), and 0.06 at z+ = 1e4."""
    a, b = wall_profiles["differential"], wall_profiles["vandriest"]
    diff = np.abs(a.u - b.u)
    assert 0.30 < diff.max() < 0.45
    assert 20 < a.z[np.argmax(diff)] < 80
    assert diff[a.z > 1e4].max() < 0.1


def test_mixing_length_grows_as_kappa_z_far_from_the_wall(wall_profiles):
    p = wall_profiles["differential"]
    m = p.z > 1000
    np.testing.assert_allclose(np.gradient(p.ell[m], p.z[m]), KAPPA, rtol=1e-3)


def test_profile_is_converged_in_the_grid():
    """Halving dz and the stretching moves u+ at z+ = 1000 by less than 1e-4 relative."""
    coarse = clear_fluid_profile(WALL, ColumnGrid(0.0, 2e4, 0.04, 2.0, 1.04))
    fine = clear_fluid_profile(WALL, WALL_GRID)
    uc, uf = np.interp(1000, coarse.z, coarse.u), np.interp(1000, fine.z, fine.u)
    assert abs(uc - uf) / uf < 1e-4


def test_still_fluid_without_grains_stays_at_rest():
    p = clear_fluid_profile(ColumnParams(rho=1.0, nu=1.0, ustar=0.0), ColumnGrid(0.0, 10.0, 0.1))
    assert np.all(p.u == 0.0) and np.all(p.tau_f == 0.0)


# ---------------------------------------------------------------------------
# grains

def test_drag_coefficient_limits():
    p = ColumnParams(rho=2.0, nu=0.3, ustar=0.0)
    # R_u -> 0: Stokes drag 3 pi rho nu d (Eq. 4 with R_u^c = 24)
    assert drag_coefficient(p, 1.5, 0.0) == pytest.approx(3 * math.pi * 2.0 * 0.3 * 1.5, rel=1e-14)
    # R_u -> infinity: (pi/8) rho d^2 C_d^inf |du|
    big = 1e12
    assert drag_coefficient(p, 1.5, big) / big == pytest.approx(math.pi / 8 * 2.0 * 1.5**2 * 0.5, rel=1e-5)


def test_batched_drag_coefficients_equal_the_scalar_ones_bit_for_bit():
    # the fix's path (two grains per SSE2 instruction, a scalar tail for an odd count)
    # against the scalar law at sqrt(slip^2): equal, not close, since each lane does the
    # same correctly rounded operations in the same order
    p = ColumnParams(rho=1.3, nu=0.05, ustar=0.0)
    rng = np.random.default_rng(7)
    for n in (0, 1, 2, 7, 1001):
        d = rng.uniform(0.8, 1.2, n)
        s2 = 10.0 ** rng.uniform(-12, 4, n)
        s2[: min(n, 2)] = 0.0  # a grain at rest with the fluid: the Stokes limit
        c = drag_coefficients(p, d, s2)
        scalar = np.array([drag_coefficient(p, di, math.sqrt(si)) for di, si in zip(d, s2)])
        assert c.shape == (n,)
        assert np.array_equal(c, scalar)
    assert drag_coefficients(p, 1.5, 0.0) == pytest.approx(3 * math.pi * 1.3 * 0.05 * 1.5, rel=1e-14)


def test_drag_linearisation_is_the_derivative_of_the_drag():
    p = ColumnParams(rho=1.3, nu=0.05, ustar=0.0)
    v = np.array([0.4, -0.1, 0.3])

    def fx(u):
        du = np.array([u, 0.0, 0.0]) - v
        return drag_coefficient(p, 0.9, np.linalg.norm(du)) * du[0]

    for u0 in (0.0, 0.4, 2.0, 30.0):
        beta, force = drag_linearised(p, 0.9, u0, *v)
        h = 1e-6 * max(1.0, u0)
        assert beta == pytest.approx((fx(u0 + h) - fx(u0 - h)) / (2 * h), rel=1e-6)
        assert force == pytest.approx(fx(u0), rel=1e-12, abs=1e-15)


def test_slice_volumes_add_up_to_the_grain_volumes():
    rng = np.random.default_rng(3)
    z, r = rng.uniform(1, 9, 200), rng.uniform(0.3, 0.7, 200)
    col = Column(WALL, ColumnGrid(0.0, 10.0, 0.013, 4.0, 1.1, 0.5))
    col.add_grains(z, r, 1.0, 0.0)
    col.end_sample(2.0)
    col.end_block()
    phi, _, _ = col.cell_data()
    total = np.sum(phi * 2.0 * np.diff(col.z))
    assert total == pytest.approx(np.sum(4 / 3 * np.pi * r**3), rel=1e-12)


def _uniform_bed(phi_b, zlo=-6.0, zhi=40.0, dz=0.01):
    """Monodisperse static bed of volume fraction phi_b below z = 0 (cells), d = 1."""
    params = ColumnParams(rho=1.0, nu=0.1, ustar=0.3, bed_average=1.0)
    col = Column(params, ColumnGrid(zlo, zhi, dz, -zlo + 2.0, 1.05, 1.0))
    phi = np.where(col.z_mid < 0.0, phi_b, 0.0)
    u = np.zeros(col.cells)
    for _ in range(30):  # drag linearised around the last profile (Eq. 4), Newton
        b, f = drag_linearised(params, 1.0, u)   # F_x = beta (u - u0) + f per grain volume
        col.set_cells(phi, phi * b / (math.pi / 6), phi * (b * u - f) / (math.pi / 6))
        prof = col.solve()
        u = col.velocity(col.z_mid)
    return col, prof


@pytest.mark.parametrize("phi_b", [0.5, 0.6])
def test_velocity_decays_in_a_static_bed_with_the_penetration_length(phi_b):
    """Eqs. 22-23: u ~ exp(z/lambda_b), lambda_b = d sqrt((1-phi_b)/(18 phi_b))."""
    col, prof = _uniform_bed(phi_b)
    m = (prof.z > -4.0) & (prof.z < -1.0)
    lam = 1.0 / np.polyfit(prof.z[m], np.log(prof.u[m]), 1)[0]
    expected = math.sqrt((1 - phi_b) / (18 * phi_b))
    assert lam == pytest.approx(expected, rel=2e-3)
    # the solver's own lambda_b (from the measured drag at the slip speed ~1e-10 there)
    assert prof.lambda_b == pytest.approx(expected, rel=1e-4) and prof.bed_mode


def test_profile_does_not_depend_on_where_the_column_starts():
    """Sec. II.D.2: integration may start anywhere well inside the bed.  Starting 3 d
    instead of 6 d deep changes u by 3e-6 relative (measured): the bottom asymptote
    is exact for a uniform bed, the grid differs."""
    _, deep = _uniform_bed(0.6, zlo=-6.0)
    _, shallow = _uniform_bed(0.6, zlo=-3.0)
    z = np.array([-1.0, 0.0, 1.0, 5.0, 30.0])
    np.testing.assert_allclose(np.interp(z, shallow.z, shallow.u), np.interp(z, deep.z, deep.u), rtol=2e-5)


def test_momentum_budget_holds_to_round_off_in_a_transport_layer():
    """Eq. 16: tau_f + tau_p = rho u_*^2 at every height, for grains that move
    (gamma > 0) over a bed; and tau_f falls towards 0 deep in the bed."""
    params = ColumnParams(rho=0.5, nu=0.1, ustar=0.4, bed_average=1.0)
    col = Column(params, ColumnGrid(-6.0, 60.0, 0.02, 10.0, 1.05, 1.0))
    zm = col.z_mid
    phi = 0.3 * (1 - np.tanh(zm / 0.7))                        # bed below 0, transport layer above
    up = np.clip(2.0 * (zm + 1.0), 0.0, None)                  # grain velocity growing from the bed
    beta = phi * drag_coefficient(params, 1.0, 0.5) / (math.pi / 6)
    col.set_cells(phi, beta, beta * up)
    p = col.solve()
    T = params.rho * params.ustar**2
    assert np.max(np.abs(p.tau_f + p.tau_p - T)) < 1e-12 * T
    assert abs(p.tau_f[0]) < 1e-3 * T
    assert p.tau_f[-1] == pytest.approx(T, rel=1e-13)


@pytest.mark.parametrize("bad,quantity", [("phi", "phi"), ("beta", "beta")])
def test_unphysical_cell_data_is_an_error_naming_quantity_and_height(bad, quantity):
    col = Column(WALL, ColumnGrid(0.0, 10.0, 0.5, stretch=1.0))
    phi, beta = np.zeros(col.cells), np.zeros(col.cells)
    if bad == "phi":
        phi[4] = 1.0
    else:
        beta[4] = -1.0
    col.set_cells(phi, beta)
    with pytest.raises(ColumnError, match=rf"{quantity} = .* at z = 2\.25"):
        col.solve()


@pytest.mark.parametrize("grid,message", [
    (ColumnGrid(1.0, 1.0, 0.1), "zhi > zlo"),
    (ColumnGrid(0.0, 1.0, 0.0), "dz must be > 0"),
    (ColumnGrid(0.0, 1.0, 0.1, stretch=0.9), "stretch must be >= 1"),
    (ColumnGrid(0.0, 1.0, 0.1, dzmax=0.05), "dzmax must be >= dz"),
])
def test_bad_grid_is_rejected(grid, message):
    with pytest.raises(ColumnError, match=message):
        Column(WALL, grid)


def test_velocity_interpolation_passes_through_nodes_with_their_slopes():
    col = Column(WALL, ColumnGrid(0.0, 100.0, 0.2, 1.0, 1.1))
    p = col.solve()
    np.testing.assert_allclose(col.velocity(p.z[1:-1]), p.u[1:-1], rtol=1e-13)
    h = 1e-6
    zz = p.z[5:40]
    np.testing.assert_allclose((col.velocity(zz + h) - col.velocity(zz - h)) / (2 * h), p.dudz[5:40], rtol=1e-5)


def test_static_bed_helper_settles_the_drag_coefficients():
    rng = np.random.default_rng(0)
    # a loose random monolayer-ish bed of spheres between z = 0 and 4
    z = rng.uniform(0.5, 3.5, 400)
    r = np.full(400, 0.5)
    params = ColumnParams(rho=1.0, nu=0.1, ustar=0.3, bed_average=1.0)
    col = Column(params, ColumnGrid(1.0, 30.0, 0.02, 4.0, 1.05, 1.0))
    p = static_bed_profile(col, z, r, area=200.0)
    assert p.extra["drag_iterations"] < 30
    assert np.max(np.abs(p.tau_f + p.tau_p - 0.09)) < 1e-12


# ---------------------------------------------------------------------------
# momentum exchange: what the column loses, the grains receive (Eqs. 8-9, 14-18)

def _curved_column(zmin, zmax, archimedes=True, seed=5):
    """A bed with a transport layer, solved once: a near-exponential profile in the bed
    (decay length ~0.2 d, strongly convex at the scale of a grain), and 400 synthetic
    grains centred in [zmin, zmax], at rest up to z = 0.5 and moving above."""
    params = ColumnParams(rho=0.95, nu=0.1, ustar=0.55, bed_average=1.0, archimedes=archimedes)
    col = Column(params, ColumnGrid(-6.0, 40.0, 0.02, 10.0, 1.05, 1.0))
    zm = col.z_mid
    phi = 0.3 * (1 - np.tanh(zm / 0.3))
    beta = phi * drag_coefficient(params, 1.0, 0.5) / (math.pi / 6)
    col.set_cells(phi, beta, beta * np.clip(zm + 1.0, 0.0, None))
    col.solve()
    rng = np.random.default_rng(seed)
    n = 400
    z = rng.uniform(zmin, zmax, n)
    r = rng.uniform(0.4, 0.6, n)
    v = np.where(z > 0.5, rng.uniform(0.0, 2.0, n), 0.0)
    inside = z > col.z[0]
    beta_p, force_p = drag_linearised(params, 2 * r, np.where(inside, col.velocity(z), 0.0), v, 0.0, 0.1 * v)
    beta_p, force_p = np.where(inside, beta_p, 0.0), np.where(inside, force_p, 0.0)
    return params, col, z, r, beta_p, force_p


def test_column_takes_exactly_the_drag_the_grains_receive_in_a_curved_profile():
    """At the profile the drag was linearised at, the fluid's sink (int F_x dz) equals the
    sum of the grains' own forces f_p (Eq. 8) to round-off, although the profile is far
    from linear over a grain: spreading each grain's linearised drag over its sphere would
    take beta_p (<u>_sphere - u(z_p)) more, which the check below shows is not small."""
    params, col, z, r, beta_p, force_p = _curved_column(-3.0, 0.0)   # at rest in the bed and at its surface
    area = 100.0
    col.add_grains(z, r, beta_p, force_p)
    col.end_sample(area)
    col.end_block(1.0)
    budget = col.momentum_budget()
    assert budget["drag"] * area == pytest.approx(force_p.sum(), rel=1e-12)
    # what the landed slice-spread form would have taken in addition: large here
    zz = np.linspace(-1, 1, 2001)
    w = 1 - zz**2
    u_sphere = np.array([np.trapezoid(w * col.velocity(zc + rc * zz), zz) / np.trapezoid(w, zz)
                         for zc, rc in zip(z, r)])
    excess = np.sum(beta_p * (u_sphere - col.velocity(z)) * (z > col.z[0]))
    assert abs(excess) > 0.05 * abs(force_p.sum())


@pytest.mark.parametrize("archimedes", [True, False])
def test_grains_receive_the_archimedes_force_the_column_gives(archimedes):
    """Eq. 14's horizontal term on each grain is the integral of dtau/dz over its sphere;
    summed over the grains that make phi it equals the column's int phi dtau/dz dz (the
    1/(1 - phi) part of Eqs. 15, 18b) to round-off, and each grain's value equals a
    brute-force quadrature of the cell values over the sphere's slices."""
    # some grains centred below zlo = -6, some poking out of it, some moving above the bed
    params, col, z, r, beta_p, force_p = _curved_column(-6.3, 3.0, archimedes)
    area = 100.0
    col.add_grains(z, r, beta_p, force_p)
    col.end_sample(area)
    col.end_block(1.0)
    col.solve()
    arch = col.archimedes_force(z, r)
    budget = col.momentum_budget()
    if not archimedes:
        assert np.all(arch == 0.0) and budget["archimedes"] == 0.0
        return
    # to round-off: the cells' volumes come from an O(1) cubic accumulation (~1e-11 relative)
    assert arch.sum() == pytest.approx(budget["archimedes"] * area, rel=1e-9)
    assert budget["drag"] + budget["archimedes"] == pytest.approx(budget["loss"], rel=1e-9)
    # brute force for a few grains: midpoint rule on 20,000 slices, cells piecewise constant
    for i in (0, 7, 42, 123):
        s = np.linspace(max(z[i] - r[i], col.z[0]), z[i] + r[i], 20001)
        mid = 0.5 * (s[1:] + s[:-1])
        dv = math.pi * (r[i] ** 2 - (mid - z[i]) ** 2) * np.diff(s)
        brute = np.sum(dv * col.dtau_dz(mid))
        assert arch[i] == pytest.approx(brute, rel=2e-3, abs=1e-9 * abs(arch).max())


def _sphere_below(zc, r, z):
    h = np.clip(z - (zc - r), 0.0, 2 * r)
    return np.pi * h * h * (3 * r - h) / 3


@pytest.mark.parametrize("dz", [0.013, 0.3])
def test_every_cell_gets_the_exact_slice_volume(dz):
    """Eq. 10 by exact slices, cell by cell, for grains crossing many cells (the O(1)
    accumulation) and few (direct slices), some cut by zlo: against the closed form."""
    rng = np.random.default_rng(11)
    z, r = rng.uniform(-0.3, 9.5, 300), rng.uniform(0.3, 0.7, 300)
    col = Column(WALL, ColumnGrid(0.0, 10.0, dz, 5.0, 1.1, 0.5))
    col.add_grains(z, r, 0.0, 0.0)
    col.end_sample(1.0)
    col.end_block()
    phi, _, _ = col.cell_data()
    lo, hi = col.z[:-1], col.z[1:]
    expected = np.array([np.sum(_sphere_below(z, r, b) - _sphere_below(z, r, a)) for a, b in zip(lo, hi)])
    np.testing.assert_allclose(phi * np.diff(col.z), expected, rtol=1e-10, atol=1e-12)


def test_the_fix_batched_loop_gives_the_per_grain_path_bit_for_bit():
    """Column::fluid_on_grains (the fix's loop over a block, its tables in locals) against
    Column::fluid_on_grain grain by grain: the same bits everywhere the fix asks, below the
    column, poking into it, on and beside nodes, in the stretched zone and at its top
    (z = zhi exactly, the path of velocity()), with and without a grain at the top in the
    batch; and before the first solve."""
    params, col, z, r, _, _ = _curved_column(-6.4, 39.8)
    nodes = col.z[(col.z > col.z[0]) & (col.z < col.z[-1])]
    z = np.concatenate([z, nodes, nodes + 1e-15, np.nextafter(nodes, -np.inf), [col.z[0], col.z[-1] - 0.3]])
    r = np.concatenate([r, np.full(3 * len(nodes) + 2, 0.5)])
    for zz, rr in ((z, r), (np.append(z, col.z[-1]), np.append(r, 0.4))):
        u, arch = col.fluid_on_grain(zz, rr)
        ub, archb = col.fluid_on_grain(zz, rr, batched=True)
        assert np.array_equal(u, ub) and np.array_equal(arch, archb)
        assert np.count_nonzero(arch) > len(zz) // 2 and np.count_nonzero(u) > len(zz) // 2
    fresh = Column(params, ColumnGrid(-6.0, 40.0, 0.02, 10.0, 1.05, 1.0))  # before its first solve
    u, arch = fresh.fluid_on_grain(z, r)
    ub, archb = fresh.fluid_on_grain(z, r, batched=True)
    assert np.array_equal(u, ub) and np.array_equal(arch, archb)


def test_the_fix_per_grain_path_gives_the_velocity_and_archimedes_force_of_the_column():
    """Column::fluid_on_grain (what the fix applies, branch-free lookups that may pick the
    cell beside a node) against velocity() and archimedes_force() (the located cell):
    grains below the column, poking into it, in the fine zone, in the stretched zone and
    cut by its top, and centres exactly on nodes, where both neighbouring cubics apply."""
    params, col, z, r, _, _ = _curved_column(-6.4, 39.8)
    nodes = col.z[(col.z > col.z[0]) & (col.z < col.z[-1])]
    z = np.concatenate([z, nodes, nodes + 1e-15, np.nextafter(nodes, -np.inf)])
    r = np.concatenate([r, np.full(3 * len(nodes), 0.5)])
    u, arch = col.fluid_on_grain(z, r)
    u_ref, arch_ref = col.velocity(z), col.archimedes_force(z, r)
    scale_u = np.abs(u_ref).max()
    assert np.abs(u - u_ref).max() <= 1e-13 * scale_u
    assert np.abs(arch - arch_ref).max() <= 1e-13 * np.abs(arch_ref).max()
    assert np.all(u[z <= col.z[0]] == 0.0)  # fluid at rest below the column
    assert np.count_nonzero(arch[(z <= col.z[0]) & (z + r > col.z[0])]) > 0  # poking in
