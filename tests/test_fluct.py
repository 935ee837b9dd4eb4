"""The turbulent fluctuation model (rans_column_fluct.h) on its own, through
build/librans_column.so: the counter-based generator (known answers, moments,
independence, determinism), the model's coefficients from a solved column (Eq. 19's shear
stress, the eddy viscosity), tracer dispersion against the model's analytic diffusivity,
the well-mixed condition in the inhomogeneous near-wall layer, and the fluctuating drag as
the column samples it."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import stats
from scipy.special import ndtri

from sedtrans.column import Column, ColumnError, ColumnGrid, ColumnParams, drag_linearised, static_bed_profile
from sedtrans.fluct import (FluctParams, FluctProfile, initial_state, normal_quantile, normals, ou_dispersion,
                            philox4x64, taylor_dispersion, tracer_walk)

MASK = 2**64 - 1

# ---------------------------------------------------------------------------
# the generator


@pytest.mark.parametrize("key, counter, expected", [
    ((0, 0), (0, 0, 0, 0), (0x16554d9eca36314c, 0xdb20fe9d672d0fdc, 0xd7e772cee186176b, 0x7e68b68aec7ba23b)),
    ((MASK, MASK), (MASK,) * 4, (0x87b092c3013fe90b, 0x438c3c67be8d0224, 0x9cc7d7c69cd777b6, 0xa09caebf594f0ba0)),
    ((0x452821e638d01377, 0xbe5466cf34e90c6c),
     (0x243f6a8885a308d3, 0x13198a2e03707344, 0xa4093822299f31d0, 0x082efa98ec4e6c89),
     (0xa528f45403e61d95, 0x38c72dbd566e9788, 0xa5a1610e72fd18b5, 0x57bd43b5e52b7fe6)),
], ids=["zeros", "ones", "pi"])
def test_philox_gives_the_random123_known_answers(key, counter, expected):
    """Philox4x64-10's known-answer vectors (Random123's kat_vectors)."""
    assert [int(w) for w in philox4x64(key, counter)] == list(expected)


def test_philox_matches_numpys_philox():
    """numpy's Philox (4x64-10) is an independent implementation: it increments its counter
    before each block, so the block of counter c is its first output from counter c - 1."""
    rng = np.random.default_rng(5)
    for _ in range(20):
        key = rng.integers(0, MASK, 2, dtype=np.uint64, endpoint=True)
        counter = rng.integers(0, MASK, 4, dtype=np.uint64, endpoint=True)
        counter[0] |= np.uint64(1)  # no borrow into the higher words when subtracting 1
        before = counter.copy()
        before[0] -= np.uint64(1)
        assert np.array_equal(philox4x64(key, counter), np.random.Philox(key=key, counter=before).random_raw(4))


def test_normals_are_the_normal_quantiles_of_the_philox_words():
    """Each normal is the standard normal quantile (scipy's ndtri) of its Philox word's top 52
    bits as the uniform (k + 1/2) 2^-52, the block being that of key (seed, 0) and counter
    (index, tag, stream, 0): AS 241 to 2e-15 relative, tails included (down to the
    smallest uniform, 2^-53: |x| = 8.21)."""
    tags = np.arange(3000)
    for stream, word in (("update", 0), ("initial", 1)):
        x = normals(5, tags, 9, stream=stream)
        words = np.array([philox4x64((5, 0), (9, t, word, 0)) for t in tags])
        p = ((words >> np.uint64(12)).astype(float) + 0.5) * 2.0**-52
        np.testing.assert_allclose(x, ndtri(p), rtol=2e-15, atol=2e-15)
    extreme = np.array([0, 1 << 12, (1 << 64) - 1, (1 << 63) + (1 << 11), 0x6ccccccccccccccc], dtype=np.uint64)
    p = ((extreme >> np.uint64(12)).astype(float) + 0.5) * 2.0**-52
    np.testing.assert_allclose(normal_quantile(extreme), ndtri(p), rtol=2e-15, atol=2e-15)
    assert ndtri(2.0**-53) == pytest.approx(-8.2095, abs=1e-4)


N_DRAWS = 250_000  # blocks: 1e6 normals


@pytest.fixture(scope="module")
def draws():
    return normals(2024, np.arange(N_DRAWS), 17)


def test_normals_have_the_moments_of_a_standard_normal(draws):
    """Mean, variance, skewness and excess kurtosis of 1e6 normals within 5 standard errors
    (sqrt(1/N), sqrt(2/N), sqrt(6/N), sqrt(24/N)), and the Kolmogorov-Smirnov statistic
    below its p = 1e-3 critical value 1.95/sqrt(N).  Measured: -0.26, -0.86, -0.40, +0.71
    standard errors, KS 0.50/sqrt(N) (p = 0.96)."""
    x = draws.ravel()
    n = x.size
    assert abs(x.mean()) < 5 * np.sqrt(1 / n)
    assert abs(x.var() - 1) < 5 * np.sqrt(2 / n)
    assert abs(stats.skew(x)) < 5 * np.sqrt(6 / n)
    assert abs(stats.kurtosis(x)) < 5 * np.sqrt(24 / n)
    assert stats.kstest(x, "norm").statistic < 1.95 / np.sqrt(n)


def test_normals_are_uncorrelated_across_lanes_tags_indices_streams_and_seeds(draws):
    """Correlation coefficients between the four lanes of a block, between neighbouring tags,
    neighbouring indices, the update and initial streams and two seeds: each below 5/sqrt(N)
    (5 standard errors of a correlation of independent samples)."""
    bound = 5 / np.sqrt(N_DRAWS)
    tags = np.arange(N_DRAWS)
    pairs = [(draws[:, i], draws[:, j]) for i in range(4) for j in range(i + 1, 4)]
    pairs.append((draws[:-1, 0], draws[1:, 0]))  # tag and tag + 1
    pairs.append((draws[:, 0], normals(2024, tags, 18)[:, 0]))  # index and index + 1
    pairs.append((draws[:, 0], normals(2024, tags, 17, stream="initial")[:, 0]))
    pairs.append((draws[:, 0], normals(2025, tags, 17)[:, 0]))
    # squares too: a dependence in the amplitudes would show there
    pairs.append((draws[:, 0] ** 2, draws[:, 1] ** 2))
    for a, b in pairs:
        assert abs(np.corrcoef(a, b)[0, 1]) < bound


def test_draws_are_a_pure_function_of_seed_tag_and_index():
    """The same (seed, tag, index) gives the same bits, whatever the order of the grains or how
    they are split between calls (ranks); another seed, tag or index gives other numbers."""
    tags = np.arange(1000, 2000)
    ref = normals(9, tags, 123456789)
    perm = np.random.default_rng(1).permutation(len(tags))
    assert np.array_equal(normals(9, tags[perm], 123456789), ref[perm])
    assert np.array_equal(np.concatenate([normals(9, tags[:300], 123456789), normals(9, tags[300:], 123456789)]), ref)
    assert np.array_equal(normals(9, tags, 123456789), ref)
    for other in (normals(10, tags, 123456789), normals(9, tags + 1, 123456789), normals(9, tags, 123456790)):
        assert not np.any(other == ref)


def test_a_grains_updates_do_not_depend_on_the_order_the_ranks_or_a_restart(wall):
    """advance() is state in, state out: shuffled grains, grains split over two calls (two
    ranks) and a walk stopped after 7 updates and continued from its saved heights and states
    (a restart) give the same bits as one uninterrupted walk."""
    _, _, fp = wall
    z0 = np.random.default_rng(2).uniform(1.0, 200.0, 500)
    tags = np.arange(500)
    eta0 = initial_state(6, tags, 0)
    ref, ref_v = fp.advance(z0, 0.3, 6, tags, 40, eta0)
    perm = np.random.default_rng(3).permutation(500)
    eta, v = fp.advance(z0[perm], 0.3, 6, tags[perm], 40, eta0[perm])
    assert np.array_equal(eta, ref[perm]) and np.array_equal(v, ref_v[perm])
    halves = [fp.advance(z0[s], 0.3, 6, tags[s], 40, eta0[s]) for s in (slice(0, 170), slice(170, None))]
    assert np.array_equal(np.concatenate([h[0] for h in halves]), ref)
    whole = tracer_walk(fp, z0, 0.3, 20, 6)
    z, eta = tracer_walk(fp, z0, 0.3, 7, 6)
    restarted = tracer_walk(fp, z.copy(), 0.3, 13, 6, eta=eta.copy(), first_index=8)
    assert np.array_equal(restarted[0], whole[0]) and np.array_equal(restarted[1], whole[1])


# ---------------------------------------------------------------------------
# the model's coefficients from a clear-fluid column (wall units)

WALL = ColumnParams(rho=1.0, nu=1.0, ustar=1.0)
WALL_GRID = ColumnGrid(0.0, 1000.0, 0.05, 2.0, 1.03)


@pytest.fixture(scope="module")
def wall():
    col = Column(WALL, WALL_GRID)
    prof = col.solve()
    return col, prof, FluctProfile.from_column(col)


def test_coefficients_at_the_nodes_are_eq19s_stress_and_eddy_viscosity(wall):
    """At every node: sigma_z = C_z |l du/dz|, so that -<u'w'> = sigma_x sigma_z |corr| is
    Eq. 19's Reynolds stress l^2 |du/dz| du/dz; K = sigma_z^2 T_L is the eddy viscosity
    nu_t = l^2 |du/dz| (Sc = 1); in the log layer sigma_z -> 1.27 u_* and T_L -> 0.25 z/u_*."""
    _, prof, fp = wall
    p = FluctParams()
    q = fp.local(prof.z[1:-1])  # inside the cells' ends: the node values
    sx, sz = q["sigma"][:, 0], q["sigma"][:, 2]
    reynolds = (prof.ell**2 * np.abs(prof.dudz) * prof.dudz)[1:-1]
    np.testing.assert_allclose(-q["corr"] * sx * sz, reynolds, rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(sz, p.sigma_z * prof.ell[1:-1] * prof.dudz[1:-1], rtol=1e-12)
    np.testing.assert_allclose(fp.diffusivity(prof.z[1:-1]), (prof.ell**2 * np.abs(prof.dudz))[1:-1], rtol=1e-12)
    log_layer = (prof.z > 300) & (prof.z < 700)
    assert np.all(np.abs(sz[log_layer[1:-1]] / 1.27 - 1) < 0.03)  # l du/dz -> u_* (l -> kappa z)
    T = fp.lifetime(prof.z[log_layer])
    np.testing.assert_allclose(T * WALL.ustar / prof.z[log_layer], 0.4 / 1.27**2, rtol=0.03)


def test_sampled_fluctuations_have_the_model_variances_and_eq19s_shear_stress(wall):
    """2e5 grains at z = 50 nu/u_* (buffer to log layer), each with its own stationary state:
    <u'^2>, <v'^2>, <w'^2> against sigma^2 (5 standard errors, sqrt(2/N) relative) and <u'w'>
    against -l^2 |du/dz| du/dz (5 standard errors of a covariance, sqrt((1 + r^2)/N))."""
    col, prof, fp = wall
    n, z = 200_000, 50.0
    tags = np.arange(n)
    _, v = fp.advance(np.full(n, z), 1.0, 4, tags, 1, initial_state(4, tags, 0))
    q = fp.local(z)
    sigma, corr = q["sigma"], float(q["corr"])
    np.testing.assert_allclose(v.var(axis=0), sigma**2, rtol=5 * np.sqrt(2 / n))
    ell, dudz = np.interp(z, prof.z, prof.ell), np.interp(z, prof.z, prof.dudz)
    # u_t = l du/dz is linear between nodes: compare with the same interpolation
    ut = np.interp(z, prof.z, prof.ell * prof.dudz)
    assert ut == pytest.approx(ell * dudz, rel=1e-3)
    se = sigma[0] * sigma[2] * np.sqrt((1 + corr**2) / n)
    assert np.mean(v[:, 0] * v[:, 2]) == pytest.approx(-ut * abs(ut), abs=5 * se)


def test_no_turbulence_below_the_column_and_none_in_a_still_fluid():
    """Below zlo (inside a bed) and in a still fluid (u_* = 0: du/dz = 0, T_L infinite) the
    grains see no fluctuation, and their states stay finite."""
    col = Column(ColumnParams(rho=1.0, nu=1.0, ustar=0.0), ColumnGrid(1.0, 10.0, 0.1))
    col.solve()
    fp = FluctProfile.from_column(col)
    eta, v = fp.advance([0.5, 5.0], 1.0, 1, [1, 2], 1, np.ones((2, 3)))
    assert np.all(v == 0.0) and np.all(np.isfinite(eta))
    q = fp.local(0.5)
    assert np.all(q["sigma"] == 0.0) and q["dsigma_dz"] == 0.0


# ---------------------------------------------------------------------------
# tracer dispersion: homogeneous turbulence, exact

def test_a_tracer_spreads_as_the_models_ornstein_uhlenbeck_dispersion():
    """5e4 tracers of negligible inertia (dz = w' dt) in homogeneous turbulence (sigma_z, T_L
    constant: u_t = du/dz = 1), each from its stationary state: the sample variance of the
    displacement after N updates of dt = T_L/10 against the exact variance of the discrete
    model (ou_dispersion) at t = T_L/2, 2 T_L and 20 T_L.  The displacement is a sum of
    Gaussians, so the sample variance scatters by sqrt(2/(M - 1)) = 0.63% relative: tolerance
    4 of those.  The discrete model is Taylor's continuous result to second order in dt/T_L
    (0.7%, 0.2%, 0.09% at the three times: below (dt/T_L)^2), and at 20 T_L its variance is
    2 K (t - T_L) to 1e-9, K = sigma_z^2 T_L: the tracer spreads as 2 K t.  Measured: +0.40%,
    +0.69%, +0.74% at the three times."""
    fp = FluctProfile.from_nodes([0.0, 1e9], [1.0, 1.0], [1.0, 1.0])
    q = fp.local(5e8)
    sigma_z, lifetime = float(q["sigma"][2]), 1.0 / float(q["rate"])
    assert sigma_z == pytest.approx(FluctParams().sigma_z) and lifetime == pytest.approx(1 / 1.27**2)
    K = float(fp.diffusivity(5e8))
    assert K == pytest.approx(1.0)  # nu_t = l^2 |du/dz| = u_t^2/|du/dz|
    m, dt = 50_000, lifetime / 10
    z, eta, done = np.full(m, 5e8), None, 0
    for n in (5, 20, 200):
        z, eta = tracer_walk(fp, z, dt, n - done, 11, eta=eta, first_index=done + 1)
        done = n
        var = np.var(z - 5e8, ddof=1)
        exact = ou_dispersion(n, dt, sigma_z, lifetime)
        assert var / exact - 1 == pytest.approx(0, abs=4 * np.sqrt(2 / (m - 1)))
        assert abs(exact / taylor_dispersion(n * dt, sigma_z, lifetime) - 1) < (dt / lifetime) ** 2
    t = 200 * dt
    assert taylor_dispersion(t, sigma_z, lifetime) == pytest.approx(2 * K * (t - lifetime), rel=1e-9)


# ---------------------------------------------------------------------------
# the well-mixed condition in inhomogeneous turbulence (Thomson 1987)

def _near_wall_tracers(fp, drift: bool, m=10_000, dt=0.1, steps=1000, za=2.0, zb=60.0):
    """m tracers spread uniformly over [za, zb] (wall units: viscous sub-layer to log layer,
    sigma_z from 0.025 to 1.24 u_*), between reflecting walls, after `steps` updates of dt:
    their counts in 10 bins.  Without the drift: the same draws and Ornstein-Uhlenbeck step
    with d sigma_z/dz = 0."""
    z = np.random.default_rng(1).uniform(za, zb, m)
    if drift:
        z, _ = tracer_walk(fp, z, dt, steps, 3, walls=(za, zb))
    else:
        tags = np.arange(m)
        eta = initial_state(3, tags, 0)
        for n in range(1, steps + 1):
            q, xi = fp.local(z), normals(3, tags, n)[:, :3]
            a = np.exp(-q["rate"] * dt)[:, None]
            eta = a * eta + np.sqrt(1 - a**2) * xi
            z = z + q["sigma"][:, 2] * eta[:, 2] * dt
            for wall_z, out in ((za, z < za), (zb, z > zb)):
                z[out] = 2 * wall_z - z[out]
                eta[out, 2] *= -1
    counts, _ = np.histogram(z, bins=10, range=(za, zb))
    return counts


def test_tracers_stay_well_mixed_where_the_turbulence_is_inhomogeneous(wall):
    """Uniform tracers over the near-wall layer stay uniform after t = 100 nu/u_*^2 (the drift
    d sigma_z/dz at work): chi^2 of 10 bins below 33.7 (p = 1e-4 at 9 degrees of freedom).
    The same draws without the drift pile up where sigma_z is small (the lowest bin: 1.74x
    its share, chi^2 = 615 measured): the test can fail.  Measured with the drift:
    chi^2 = 10.9, dt = 0.1 nu/u_*^2 = T_L/6 at the wall (at dt = 0.2 the lowest bin starts to
    show the step, +9%)."""
    _, _, fp = wall
    counts = _near_wall_tracers(fp, drift=True)
    expected = counts.sum() / counts.size
    assert np.sum((counts - expected) ** 2 / expected) < stats.chi2.ppf(1 - 1e-4, counts.size - 1)
    control = _near_wall_tracers(fp, drift=False)
    assert control[0] / expected > 1.4
    assert np.sum((control - expected) ** 2 / expected) > 200


# ---------------------------------------------------------------------------
# momentum: the column takes the drag at the fluctuating velocity

def test_the_column_takes_the_drag_the_grains_receive_at_their_fluctuating_velocity():
    """What the fix does at a sample: each grain's drag (Eqs. 3-4) at the fluid velocity it
    sees, u(z_p) + u', v', w', linearised in the mean u (drag_linearised with the slip's y and
    z parts shifted by v', w') and added to the column (Eq. 8).  At the sampled profile the
    column's drag is then the sum of the grains' fluctuating drags over the area, to
    round-off (both sides: the cell sums against the grain sum; measured 0.0); it differs
    from the drag at the mean velocity by far more than that (0.81 rho_f u_*^2 here, 11%: 40
    grains above a static bed, each at its own fluctuation); and the column solved with it
    closes its budget as without fluctuations."""
    params = ColumnParams(rho=1.0, nu=0.1, ustar=0.3, bed_average=1.0)
    grid = ColumnGrid(1.0, 30.0, 0.02, 4.0, 1.05, 1.0)
    rng = np.random.default_rng(0)
    area = 200.0
    z, r = rng.uniform(0.5, 3.5, 400), np.full(400, 0.5)  # tests/test_column.py's static bed
    col = Column(params, grid)
    static_bed_profile(col, z, r, area)  # the mean flow to fluctuate about
    # and 40 grains moving above it at half the fluid's speed, rising at 0.1 u_*
    hop = rng.uniform(4.0, 10.0, 40)
    vx = np.concatenate([np.zeros(400), 0.5 * col.velocity(hop)])
    vz = np.concatenate([np.zeros(400), np.full(40, 0.1 * params.ustar)])
    z, r = np.concatenate([z, hop]), np.full(440, 0.5)
    inside = z > col.z[0]
    fp = FluctProfile.from_column(col)
    tags = np.arange(len(z))
    _, v = fp.advance(z, 0.1, 8, tags, 1, initial_state(8, tags, 0))
    assert np.all(v[~inside] == 0.0) and np.abs(v[400:, 2]).max() > 0.5 * params.ustar
    u = np.where(inside, col.fluid_on_grain(z, r)[0], 0.0)
    vy = 0.0
    beta, force = drag_linearised(params, 2 * r, u + v[:, 0], vx, vy - v[:, 1], vz - v[:, 2])
    beta, force = np.where(inside, beta, 0.0), np.where(inside, force, 0.0)
    col.add_grains(z, r, beta, force)
    col.end_sample(area)
    col.end_block(1.0)
    T = params.rho * params.ustar**2
    assert col.momentum_budget()["drag"] == pytest.approx(force.sum() / area, rel=0, abs=1e-13 * T)
    _, mean_force = drag_linearised(params, 2 * r, u, vx, vy, vz)
    assert abs(force.sum() - np.where(inside, mean_force, 0.0).sum()) / area > 1e-3 * T
    col.solve()
    b = col.momentum_budget()
    assert b["loss"] == pytest.approx(b["drag"] + b["archimedes"], rel=0, abs=1e-9 * T)


# ---------------------------------------------------------------------------
# input checks

@pytest.mark.parametrize("kwargs, message", [
    ({"sigma_z": 0.0}, r"sigma_z = 0 is out of range: must be > 0"),
    ({"schmidt": -1.0}, r"schmidt = -1 is out of range: must be > 0"),
    ({"sigma_x": 0.5}, r"sigma_x sigma_z = 0.5 x 1.27 = 0.635 is out of range: must be >= 1"),
])
def test_bad_constants_are_errors_naming_them(kwargs, message):
    with pytest.raises(ColumnError, match=message):
        FluctProfile.from_nodes([0.0, 1.0], [1.0, 1.0], [1.0, 1.0], FluctParams(**kwargs))


@pytest.mark.parametrize("dt", [0.0, -1.0, np.inf])
def test_a_fluctuation_step_that_is_not_positive_and_finite_is_an_error_naming_it(dt):
    fp = FluctProfile.from_nodes([0.0, 1.0], [1.0, 1.0], [1.0, 1.0])
    with pytest.raises(ColumnError, match=r"dt = .* is out of range: the fluctuations' step must be > 0"):
        fp.advance([0.5], dt, 1, [1], 1, np.zeros((1, 3)))


@pytest.mark.parametrize("seed", [-1, 2**64, 1.5])
def test_a_seed_that_is_not_a_64_bit_word_is_an_error_naming_it(seed):
    with pytest.raises(ValueError, match=r"seed = .* is out of range: must be an integer in \[0, 2\^64\)"):
        normals(seed, [1], [1])


def test_a_profile_needs_one_value_per_node():
    with pytest.raises(ColumnError, match=r"one value per node \(3\)"):
        FluctProfile.from_nodes([0.0, 1.0, 2.0], [1.0, 1.0], [1.0, 1.0, 1.0])


# ---------------------------------------------------------------------------
# settling tracers: the model's own Rouse profile

@pytest.mark.slow
def test_settling_tracers_keep_the_rouse_profile_of_the_models_diffusivity(wall):
    """2e4 tracers settling at w_s = 0.2 u_* through the clear fluid's log layer (reflecting
    walls at z = 30 and 1000 nu/u_*), started on the diffusion limit of the model's own K,
    c ∝ exp(-int w_s/K dz), and walked for t = 2000 nu/u_*^2 (about the diffusion time of the
    column's top half): the interior bins (12 log-spaced, the two next to the walls left out:
    within a Lagrangian length sigma_z T_L of a wall the diffusion limit does not hold,
    measured +12% and -10% there) keep that profile (chi^2 of 10 bins below 29.6, p = 1e-3),
    and the Rouse number fitted to them (sedtrans.suspension, Poisson weights) is the one of
    the diffusion limit to 3 standard errors.  Measured: chi^2 = 8.3, 0.535 +- 0.010 against
    0.538; both above w_s/(kappa u_*) = 0.5 because the column's l is below kappa z there
    (0.73 to 0.98 of it)."""
    from scipy.integrate import cumulative_trapezoid
    from sedtrans.suspension import fit_rouse

    _, _, fp = wall
    za, zb, ws, m = 30.0, 1000.0, 0.2, 20_000
    zz = np.geomspace(za, zb, 20001)
    c = np.exp(-cumulative_trapezoid(ws / fp.diffusivity(zz), zz, initial=0))
    cdf = cumulative_trapezoid(c, zz, initial=0)
    cdf /= cdf[-1]
    z0 = np.interp(np.random.default_rng(1).uniform(0, 1, m), cdf, zz)
    z, _ = tracer_walk(fp, z0, 0.5, 4000, 3, settling_velocity=ws, walls=(za, zb))
    edges = np.geomspace(za, zb, 13)
    zc = np.sqrt(edges[1:] * edges[:-1])
    counts = np.histogram(z, edges)[0]
    expected = np.diff(np.interp(edges, zz, cdf)) * m
    inner = slice(1, -1)
    assert np.sum((counts - expected)[inner] ** 2 / expected[inner]) < stats.chi2.ppf(1 - 1e-3, 10)
    fit = fit_rouse(zc[inner], (counts / np.diff(edges))[inner], counts=counts[inner])
    limit = fit_rouse(zc[inner], (expected / np.diff(edges))[inner])
    assert fit["exponent"] == pytest.approx(limit["exponent"], abs=3 * fit.error("exponent"))
