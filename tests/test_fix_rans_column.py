"""fix rans/column inside LIGGGHTS: the validation scenes of the paper's Sec. II.D
and the fix's own guarantees (parallel, restart, errors)."""
from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

#: these run LIGGGHTS scenes (seconds each): slow, and still part of make test
pytestmark = pytest.mark.slow

from sedtrans import analysis, decks, engine, rawio, units
from sedtrans.bed import prepare_bed
from sedtrans.column import Column, ColumnGrid, ColumnParams, clear_fluid_profile, static_bed_profile
from sedtrans.scene import Scene

TINY = Scene(density_ratio=2.0, shields=0.3, length=12.0, bed_depth=6.0, column_depth=4.0)


@pytest.fixture(scope="session")
def tiny_bed(tmp_path_factory):
    return prepare_bed(TINY, cache=tmp_path_factory.mktemp("cache"))


def _run(tmp_path, template, values, nprocs=1, name=None):
    deck = tmp_path / (name or template)
    decks.write_deck(deck, template, values)
    engine.run_deck(deck.name, tmp_path, nprocs=nprocs, log_name=f"log.{deck.stem}")
    return tmp_path


def _last_profile(path):
    steps, _, table = rawio.read_fluid_profiles(path)
    return {k: v[-1] for k, v in table.items()}


# ---------------------------------------------------------------------------
# single grain settling in still fluid

@pytest.mark.parametrize("galileo", [1.0, 10.0, 100.0, 1000.0])
def test_settling_velocity_matches_closed_form(tmp_path, galileo):
    """Eqs. 3-4 with the buoyant weight; Galileo number sqrt((s-1) g d^3)/nu = R_e (Eq. 28)."""
    s = 2.65
    nu = math.sqrt(s - 1.0) / galileo
    w = analysis.terminal_velocity(s, nu)
    g_eff = 1.0 - 1.0 / s                       # buoyancy-reduced gravity (no added mass)
    t_run = max(2.0, 8.0 * w / g_eff)           # > 8 relaxation times w/g_eff
    dt = 1e-3
    height = w * t_run + 6.0
    _run(tmp_path, "settling.in", {"rho_f": units.GRAIN_DENSITY / s, "nu": nu, "dt": dt,
                                   "steps": int(t_run / dt), "z0": height - 3.0, "height": height})
    steps, rec = rawio.read_ave_time(tmp_path / "settling_velocity.txt")
    vz_end = rec[-len(rec) // 10:, 1].mean()
    assert -vz_end == pytest.approx(w, rel=5e-3)
    assert rec[-1, 0] > 1.0                     # still above the floor


@pytest.mark.parametrize("galileo", [1.0, 10.0])
def test_held_fluid_force_keeps_the_settling_velocity(tmp_path, galileo):
    """``hold 50``: the whole fluid force evaluated every 50th step and held in between (a
    zero-order hold, 0.47 t_d at Galileo 1).  At a steady slip the held force is the
    every-step one, so the terminal velocity is the closed form's as at every step (5e-3,
    the first test's tolerance: measured within 1e-5 at Galileo 1 and 6e-4 at Galileo 10,
    where 8 t_d of fall leave 3e-4 of the approach), and the time-mean over each record
    (every step averaged) shows no sawtooth bias either."""
    s = 2.65
    nu = math.sqrt(s - 1.0) / galileo
    w = analysis.terminal_velocity(s, nu)
    g_eff = 1.0 - 1.0 / s
    t_run = max(2.0, 8.0 * w / g_eff)
    dt = 1e-3
    height = w * t_run + 6.0
    _run(tmp_path, "settling.in", {"rho_f": units.GRAIN_DENSITY / s, "nu": nu, "dt": dt, "hold": 50, "sample": 50,
                                   "steps": int(t_run / dt) // 1000 * 1000, "every": 1000, "rec_nevery": 1,
                                   "rec_nrepeat": 1000, "z0": height - 3.0, "height": height})
    steps, rec = rawio.read_ave_time(tmp_path / "settling_velocity.txt")
    vz_end = rec[-len(rec) // 10:, 1].mean()
    assert -vz_end == pytest.approx(w, rel=1e-3)


def _settling_history(tmp_path, galileo, hold, linear, every=20):
    """vz of a grain settling from rest over 3 t_d, recorded every ``every`` steps (the
    evaluations of holds 10 and 20 included), and the terminal velocity."""
    s = 2.65
    nu = math.sqrt(s - 1.0) / galileo
    w = analysis.terminal_velocity(s, nu)
    t_run, dt = 3.0 * w / (1.0 - 1.0 / s), 1e-3
    height = w * t_run + 6.0
    run_dir = tmp_path / f"hold{hold}_{linear}"
    run_dir.mkdir()
    _run(run_dir, "settling.in", {"rho_f": units.GRAIN_DENSITY / s, "nu": nu, "dt": dt, "hold": hold,
                                  "holdlinear": linear, "sample": 20, "steps": int(t_run / dt) // every * every,
                                  "every": every, "z0": height - 3.0, "height": height})
    _, rec = rawio.read_ave_time(run_dir / "settling_velocity.txt")
    return rec[:, 1], w


@pytest.mark.parametrize("galileo", [1.0, 10.0])
def test_linear_hold_is_second_order_in_the_hold(tmp_path, galileo):
    """A grain accelerating from rest (a transient of the slip), at holds of 10 and 20
    steps (0.09 and 0.19 t_d at Galileo 1, 0.014 and 0.028 at Galileo 10), against the
    every-step run.  Held unchanged (``holdlinear off``) the drag is forward Euler with
    step N dt: the largest velocity error is first order in N (doubling N doubles it;
    measured x2.2, x2.1; the default).  With the held drag linearised in the grain velocity
    (``on``) the first-order term is gone: the error is second order (x4.9, x3.8
    measured; at N = 10 it is 6e-5 w and 9e-6 w, against 1.6e-2 w and 2.3e-3 w held
    unchanged)."""
    ref, w = _settling_history(tmp_path, galileo, 1, "off")
    err = {}
    for linear in ("off", "on"):
        for hold in (10, 20):
            v, _ = _settling_history(tmp_path, galileo, hold, linear)
            assert v.shape == ref.shape
            err[linear, hold] = np.max(np.abs(v - ref)) / w
    assert 1.7 < err["off", 20] / err["off", 10] < 2.7          # first order
    assert 3.0 < err["on", 20] / err["on", 10] < 6.5            # second order
    assert err["on", 10] < err["off", 10] / 100.0
    assert err["off", 10] > 1e-3                                # the transient is there to be missed


# ---------------------------------------------------------------------------
# clear fluid: the fix and the Python solver are the same code

@pytest.mark.parametrize("mixing", ["differential", "vandriest"])
def test_smooth_wall_in_liggghts_equals_the_solver(tmp_path, mixing):
    _run(tmp_path, "smooth_wall.in", {"mixing": mixing, "height": 2000.0})
    got = _last_profile(tmp_path / "smooth_wall_profile.txt")
    ref = clear_fluid_profile(ColumnParams(rho=1.0, nu=1.0, ustar=1.0, mixing=mixing),
                              ColumnGrid(0.0, 2000.0, 0.02, 2.0, 1.02))
    np.testing.assert_allclose(got["z"], ref.z, rtol=1e-9)
    np.testing.assert_allclose(got["u"], ref.u, rtol=1e-8)  # two builds of one solver: round-off


# ---------------------------------------------------------------------------
# static bed

def _static_run(tmp_path, bed, nprocs=1, steps=2000, ustar=None, nu=None):
    zlo = bed.surface - TINY.column_depth
    values = {"restart_in": str(bed.restart), "zlo": zlo, "zhi": TINY.box_height, "steps": steps,
              "profile_every": max(steps, 1) if steps else 1000}
    if ustar is not None:
        values["ustar"] = ustar
    if nu is not None:
        values["nu"] = nu
    _run(tmp_path, "static_bed.in", values, nprocs=nprocs)
    return _last_profile(tmp_path / "static_bed_profile.txt"), zlo


def test_velocity_decays_in_a_static_bed_with_the_penetration_length(tmp_path, tiny_bed):
    """Eqs. 22-23 on the settled polydisperse bed, with its measured phi_b."""
    p, zlo = _static_run(tmp_path, tiny_bed)
    z = p["z"]
    m = (z > zlo + 0.7) & (z < tiny_bed.surface - 1.5)
    lam = 1.0 / np.polyfit(z[m], np.log(p["u"][m]), 1)[0]
    phi_b = tiny_bed.phi_bed
    eq23 = math.sqrt((1 - phi_b) / (18 * phi_b))
    # polydisperse grains have a mean d/d^3 that is 4% off the monodisperse one: lambda 2% longer
    assert lam == pytest.approx(eq23, rel=0.06)


def test_fix_and_python_solver_agree_on_a_static_bed(tmp_path, tiny_bed):
    p, zlo = _static_run(tmp_path, tiny_bed)
    g = tiny_bed.grains()
    params = ColumnParams(rho=TINY.fluid_density, nu=TINY.viscosity, ustar=TINY.shear_velocity, bed_average=1.0)
    col = Column.from_nodes(params, p["z"])
    ref = static_bed_profile(col, g["z"], g["radius"], TINY.length * TINY.width)
    # 20 fluid updates in the run against the converged iteration
    np.testing.assert_allclose(p["u"], ref.u, rtol=1e-6, atol=1e-9)


def test_momentum_budget_and_stress_decay_in_the_bed(tmp_path, tiny_bed):
    p, zlo = _static_run(tmp_path, tiny_bed)
    T = TINY.fluid_density * TINY.shear_velocity**2
    assert np.max(np.abs(p["tau_f"] + p["tau_p"] - T)) < 1e-9 * T     # file precision
    assert p["tau_f"][0] < 1e-3 * T


def _roughness_lengths(bed, dplus_values):
    """z0 (in d) of the static bed's column at each d u_*/nu, from the log-layer fit."""
    g = bed.grains()
    area = TINY.length * TINY.width
    z0 = {}
    for dplus in dplus_values:
        ustar, nu = 0.5, 0.5 / dplus
        params = ColumnParams(rho=1.0, nu=nu, ustar=ustar, bed_average=1.0)
        dz = 0.2 * min(0.19, nu / ustar)
        zlo = bed.surface - 4.0
        col = Column(params, ColumnGrid(zlo, zlo + 4.0 + 3000.0 * max(1.0, nu / ustar), dz, 6.0, 1.05))
        prof = static_bed_profile(col, g["z"], g["radius"], area)
        zr = prof.z - bed.surface
        top = zr[-1]
        z0[dplus] = analysis.roughness_length(zr, prof.u, ustar, 0.05 * top, 0.2 * top, params.kappa)
    return z0


def test_roughness_length_has_smooth_and_rough_regimes(tiny_bed, tmp_path_factory):
    """Fig. 2 on settled beds: z0 ~ 0.13 nu/u_* for d u_*/nu <~ 1 (smooth, the same on every
    bed), z0 ~ d/8 at d u_*/nu ~ 100 (rough).  The rough value is the surface's, and a 12 d
    bed has a dozen surface grains: on nine tiny beds (seeds 1-3, each settled at t_c/15,
    t_c/25 and t_c/50) z0/d at d+ = 100 ran 0.107-0.206 and at d+ = 60 0.061-0.136, so the
    rough regime is asserted on the mean of three beds.  Beyond d+ ~ 200 z0/d keeps growing
    (0.47 at 300) as Eq. 26 lets turbulence into the bed."""
    cache = tmp_path_factory.mktemp("roughcache")
    beds = [tiny_bed] + [prepare_bed(dataclasses.replace(TINY, seed=seed), cache=cache) for seed in (2, 3)]
    rough = []
    for bed in beds:
        z0 = _roughness_lengths(bed, (0.1, 0.3, 60.0, 100.0))
        smooth = [z0[d] * d for d in (0.1, 0.3)]          # z0 u_*/nu, with d = 1
        assert all(0.11 < v < 0.15 for v in smooth)
        assert smooth[0] == pytest.approx(smooth[1], rel=0.05)
        rough.append(z0[100.0])
        assert z0[100.0] > z0[60.0]                       # still growing towards the rough regime
    assert 0.08 < np.mean(rough) < 0.3                    # z0/d


# ---------------------------------------------------------------------------
# momentum conservation on a frozen bed: fluid -> grains, grain -> grain

def _frozen(tmp_path, bed, scene, **values):
    vals = {"restart_in": str(bed.restart), "zlo": bed.surface - scene.column_depth, "zhi": scene.box_height,
            "profile_every": 1000, **values}
    _run(tmp_path, "static_bed.in", vals)
    budget = np.loadtxt(tmp_path / "static_bed_budget.txt", skiprows=1) if values.get("fluid", 1) else None
    _, allfx = rawio.read_ave_time_columns(tmp_path / "static_bed_allfx.txt", ["c_allfx", "c_basefx"])
    return budget, allfx


@pytest.mark.parametrize("archimedes", ["on", "off"])
def test_frozen_bed_receives_exactly_what_the_fluid_loses(tmp_path, tiny_bed, archimedes):
    """Pairs excluded, so the x force summed over all atoms is the fluid's alone.  After 20
    solves the drag linearisation has converged (a Newton iteration on the drag law) and
    the grains receive A (rho_f u_*^2 - tau_f(zlo)) of the column's own profile."""
    budget, allfx = _frozen(tmp_path, tiny_bed, TINY, steps=2000, pairs=0, archimedes=archimedes)
    step, drag_g, arch_g, drag_c, arch_c, loss = budget[-1, 0], *budget[-1, 2:7]
    assert step == 2000
    assert allfx["c_allfx"][-1] == pytest.approx(loss, rel=1e-6)
    assert drag_g + arch_g == pytest.approx(drag_c + arch_c, rel=1e-6)
    assert drag_c + arch_c == pytest.approx(loss, rel=1e-9)
    # 4 d deep the stress left is a few 1e-6 of rho_f u_*^2 (Eqs. 22-24)
    assert loss == pytest.approx(TINY.fluid_density * TINY.shear_velocity**2 * TINY.area, rel=1e-5)
    assert (arch_g > 0) if archimedes == "on" else (arch_g == 0)
    assert np.all(allfx["c_basefx"] == 0.0)


def test_held_fluid_force_is_what_the_fluid_loses(tmp_path, tiny_bed):
    """``hold 10`` on the frozen bed, pairs excluded: the x force summed over every atom,
    averaged over every step of each budget interval, is the force the fix reports (drag +
    Archimedes, vector 1 + 2, read on a step between evaluations as well as on one) and
    the column's loss A (rho_f u_*^2 - tau_f(zlo))."""
    budget, _ = _frozen(tmp_path, tiny_bed, TINY, steps=2000, pairs=0, hold=10, budget_every=95)
    assert budget[-1, 0] == 1995 and budget[-2, 0] == 1900  # between two evaluations, and on one
    for row in budget[-2:]:
        assert row[2] + row[3] == pytest.approx(row[4] + row[5], rel=1e-6)
        assert row[4] + row[5] == pytest.approx(row[6], rel=1e-9)
    _, allfx = _frozen(tmp_path, tiny_bed, TINY, steps=2000, pairs=0, hold=10, allfx_every=1, allfx_repeat=100)
    step_g = np.loadtxt(tmp_path / "static_bed_budget.txt", skiprows=1)[-1]
    assert step_g[0] == 2000
    assert allfx["c_allfx"][-1] == pytest.approx(step_g[2] + step_g[3], rel=1e-9)
    assert step_g[6] == pytest.approx(TINY.fluid_density * TINY.shear_velocity**2 * TINY.area, rel=1e-5)
    assert np.all(allfx["c_basefx"] == 0.0)


@pytest.mark.parametrize("linear", ["on", "off"])
def test_held_fluid_force_on_moving_grains_is_what_the_fix_reports(tmp_path, tiny_bed, linear):
    """``hold 10`` on grains that move: the bed's grains, pairs excluded and gravity off, are
    set moving by the fluid alone (nve/sphere), so that their velocity, and with
    ``holdlinear on`` their drag, changes between two evaluations.  The x force summed
    over every atom by LIGGGHTS (compute reduce) is, at each step recorded, the fluid force
    the fix reports (vector 1 + 2, its own sums): on a step between two evaluations (1995)
    and on one (2000), to round-off.  The column's side (vectors 3 + 4 against 5) is its
    own profile's to the solver tolerance."""
    budget, allfx = _frozen(tmp_path, tiny_bed, TINY, steps=2000, pairs=0, hold=10, holdlinear=linear,
                            integrate=1, gravity=0.0, budget_every=5, allfx_every=5)
    steps = budget[:, 0]
    assert steps[-1] == 2000 and len(allfx["c_allfx"]) == len(steps)
    reported = budget[:, 2] + budget[:, 3]
    np.testing.assert_allclose(allfx["c_allfx"], reported, rtol=1e-10, atol=0.0)
    for row in budget[-2:]:
        assert row[4] + row[5] == pytest.approx(row[6], rel=1e-9)
    # the grains did move: from an evaluation (1990) to the step halfway to the next (1995)
    # the force is the same held unchanged, and follows the grains' velocities linearised
    held, later = reported[steps == 1990][0], reported[steps == 1995][0]
    if linear == "off":
        assert later == held
    else:
        assert abs(later - held) > 1e-9 * abs(held)


def test_held_fluid_force_is_kept_through_neighbour_list_builds(tmp_path, tiny_bed):
    """``hold 10`` keeps each grain's force from one evaluation to the next, whatever
    happens in between: on 2 ranks, grains set moving by the fluid alone (pairs excluded,
    gravity off) cross the skin, so the neighbour lists are rebuilt, the fix's grain list
    with them, and grains change rank.  The x force summed over every atom by LIGGGHTS
    (compute reduce, every step) stays that of the last evaluation (a multiple of 10) at
    every step up to the next one, to round-off (the sum's order changes), and is what the
    fix reports (vector 1 + 2).  An evaluation forced by a rebuild would change it at once:
    the grains' velocities, and so their drag, change by ~1e-3 over a hold."""
    vals = {"restart_in": str(tiny_bed.restart), "zlo": tiny_bed.surface - TINY.column_depth,
            "zhi": TINY.box_height, "profile_every": 1000, "steps": 3000, "pairs": 0, "hold": 10,
            "integrate": 1, "gravity": 0.0, "budget_every": 1, "allfx_every": 1}
    _run(tmp_path, "static_bed.in", vals, nprocs=2)
    builds = int(re.search(r"Neighbor list builds = (\d+)", (tmp_path / "log.static_bed").read_text()).group(1))
    assert builds >= 5
    budget = np.loadtxt(tmp_path / "static_bed_budget.txt", skiprows=1)
    _, allfx = rawio.read_ave_time_columns(tmp_path / "static_bed_allfx.txt", ["c_allfx", "c_basefx"])
    steps, total = budget[:, 0].astype(int), allfx["c_allfx"]
    assert len(total) == len(steps) and steps[-1] == 3000
    np.testing.assert_allclose(total, budget[:, 2] + budget[:, 3], rtol=1e-10, atol=0.0)
    evaluated = dict(zip(steps[steps % 10 == 0], total[steps % 10 == 0]))
    held = steps % 10 != 0
    last = np.array([evaluated[k - k % 10] for k in steps[held]])
    np.testing.assert_allclose(total[held], last, rtol=1e-12, atol=0.0)
    # the grains were accelerating: the force of successive evaluations differs
    changes = np.abs(np.diff(list(evaluated.values()))) / np.abs(list(evaluated.values()))[1:]
    assert np.median(changes) > 1e-6


def _held_force_check(log_text):
    """The numbers of the fix's SEDTRANS_CHECK_HOLD report on the held force: sum(applied -
    exact), sum(exact), sum|applied - exact|, then the same over the moving grains."""
    line = re.search(r"held force \(holdlinear (on|off)\), steps between evaluations: (.*)", log_text).group(2)
    line = line.replace("(|v| > 0.1)", "")
    return [float(v) for v in re.findall(r"[-+]?\d+\.?\d*(?:[eE][-+]?\d+)?", line)]


def test_the_held_drag_linearised_is_closer_to_the_every_step_drag(tmp_path, tiny_bed, monkeypatch):
    """SEDTRANS_CHECK_HOLD=1 with ``hold 10``: on the steps between evaluations the fix also
    computes the exact every-step force at the same state and sums the difference.  On
    grains set moving by the fluid (pairs excluded, gravity off, as above) the linearised
    drag is much closer to it than the drag held unchanged: sum |applied - exact| at least
    ten times smaller (measured 1e3 times: 3.7e-6 of the force against 3.9e-3; their
    velocities change smoothly, so the error is second order), and the diagnostic compares
    what it should (held unchanged, the error is that of the accelerating grains, of the
    sign of the drag's decrease)."""
    monkeypatch.setenv("SEDTRANS_CHECK_HOLD", "1")
    sums = {}
    for linear in ("off", "on"):
        run_dir = tmp_path / linear
        run_dir.mkdir()
        _frozen(run_dir, tiny_bed, TINY, steps=1000, pairs=0, hold=10, holdlinear=linear, integrate=1, gravity=0.0)
        sums[linear] = _held_force_check((run_dir / "log.static_bed").read_text())
    off, on = sums["off"], sums["on"]
    assert off[1] > 0 and on[1] == pytest.approx(off[1], rel=0.05)   # the same flow pushing the grains
    assert off[0] > 0                    # accelerating grains: the held drag is the larger one of before
    assert on[2] < off[2] / 10.0
    assert abs(on[0]) < abs(off[0]) / 10.0


def test_fluid_held_on_grains_that_do_not_move_is_the_fluid_of_every_step(tmp_path, tiny_bed):
    """``forces 100 follow 1e-3`` (the fluid at a grain held between solves unless the grain
    moves): on grains that do not move, the held fluid is the one recomputed at every step,
    so the forces and both sides of the budget are the same to round-off at every record."""
    (tmp_path / "every").mkdir()
    (tmp_path / "held").mkdir()
    every, _ = _frozen(tmp_path / "every", tiny_bed, TINY, steps=600, pairs=0)
    held, _ = _frozen(tmp_path / "held", tiny_bed, TINY, steps=600, pairs=0, forces=100, follow=1e-3)
    assert every.shape == held.shape and every.shape[0] >= 6
    np.testing.assert_allclose(held[:, 2:7], every[:, 2:7], rtol=1e-12, atol=0.0)
    assert np.all(every[:, 2] > 0)  # there is a drag to compare


def test_held_fluid_of_moving_grains_stays_within_its_bound(tmp_path, tiny_bed, monkeypatch):
    """``follow DZ`` in transport, on 2 ranks (grains change rank and are re-sorted): every
    held fluid velocity is within |du/dz| DZ <= (u_*^2/nu) DZ of the exact one at the grain's
    current height (the fix's own check, SEDTRANS_CHECK_HOLD=1, over every held grain-step)."""
    from sedtrans.deckvalues import transport_values
    from sedtrans.run import intervals
    from sedtrans.scene import RunControl
    follow = 1e-3
    scene = dataclasses.replace(TINY, fluid_follow=follow)
    vals = transport_values(scene, tiny_bed, intervals(scene, RunControl()), tiny_bed.restart, 3000)
    vals.update(with_records=0)
    monkeypatch.setenv("SEDTRANS_CHECK_HOLD", "1")
    _run(tmp_path, "transport.in", vals, nprocs=2)
    log = (tmp_path / "log.transport").read_text()
    m = re.search(r"held fluid: max \|u - u_exact\| = (\S+), max \|arch - exact\| = (\S+) over (\d+) held", log)
    assert m, "the fix did not report its check of the held fluid"
    du, held = float(m.group(1)), int(m.group(3))
    bound = scene.shear_velocity**2 / scene.viscosity * follow
    assert held > 100000       # most grain-steps were held (the bed)
    # some grains moved while held; none beyond the bound, with 1.5 for the cubic between
    # nodes, whose slope can exceed the nodal ones (measured: 0.0028 against 0.0030)
    assert 0.0 < du <= 1.5 * bound


def test_the_fix_shortcuts_change_no_number(tmp_path, tiny_bed, monkeypatch):
    """The fix visits only the grains the column can reach (a list rebuilt with the neighbour
    lists, with the skin as margin), keeps the budget's sums only on the steps they can be
    read on, and takes the fluid's samples between solves in its force pass: exact
    shortcuts.  On 2 ranks (grains change rank and are re-sorted), a transport segment with
    its records gives the same fluid profiles, budget and time series, bit for bit, as with
    SEDTRANS_FIX_PLAIN=1 (every grain every step, sums every step, samples in their own
    pass).  (The fed sample takes u from the same cubic through locate_near instead of
    locate, which can differ only by round-off at a cell boundary; it did not in any run.)"""
    from sedtrans.deckvalues import transport_values
    from sedtrans.run import intervals
    from sedtrans.scene import RunControl
    every_step = dataclasses.replace(TINY, fluid_hold=1)  # the paper's scheme (the default holds)
    iv = intervals(every_step, RunControl())
    vals = transport_values(every_step, tiny_bed, iv, tiny_bed.restart, 1500)
    out = {}
    # "follow": the keyword follow given with forces 1 holds nothing (follow only acts with
    # forces N > 1), so it too must be the same run, samples fed by the force pass
    # "hold": the held fluid force both ways
    # "offset": every sample taken by an evaluation 10 steps before the multiples of 30, summed
    # over the ranks without waiting, against the same samples each in a pass of its own
    offset = {"fluid_hold": 10, "fluid_sample": 30, "fluid_sample_offset": "on"}
    assert vals["fluid_update"] % 30 == 0
    for name, plain, extra in (("fast", None, {}), ("follow", None, {"fluid_forces": 1, "fluid_follow": 1e-3}),
                               ("hold", None, {"fluid_hold": 10}), ("plain", "1", {}),
                               ("hold_plain", "1", {"fluid_hold": 10}), ("offset", None, offset),
                               ("offset_plain", "1", offset)):
        if plain:
            monkeypatch.setenv("SEDTRANS_FIX_PLAIN", plain)
        else:
            monkeypatch.delenv("SEDTRANS_FIX_PLAIN", raising=False)
        where = tmp_path / name
        where.mkdir()
        _run(where, "transport.in", {**vals, **extra}, nprocs=2)
        assert ("without its exact shortcuts" in (where / "log.transport").read_text()) == bool(plain)
        out[name] = {f: np.loadtxt(where / f"seg_{f}.txt", skiprows=1) for f in ("fluid", "budget", "timeseries")}
    assert out["fast"]["budget"].shape[0] >= 1500 // iv.timeseries
    assert np.any(out["fast"]["timeseries"][:, 1] != 0.0)  # the grains move: a flux to compare
    for f in ("fluid", "budget", "timeseries"):
        np.testing.assert_array_equal(out["fast"][f], out["plain"][f], err_msg=f)
        np.testing.assert_array_equal(out["follow"][f], out["plain"][f], err_msg=f)
        np.testing.assert_array_equal(out["hold"][f], out["hold_plain"][f], err_msg=f)
        np.testing.assert_array_equal(out["offset"][f], out["offset_plain"][f], err_msg=f)
    assert not np.array_equal(out["hold"]["timeseries"], out["fast"]["timeseries"])  # a hold is another scheme
    # and the offset another schedule of the samples
    assert not np.array_equal(out["offset"]["fluid"], out["hold"]["fluid"])


def _contact_sum_after_restart(tmp_path, scene):
    bed = prepare_bed(scene, cache=tmp_path / "cache")
    _, allfx = _frozen(tmp_path, bed, scene, steps=200, fluid=0)
    return allfx


@pytest.mark.parametrize("geometry,width", [("planar", 1.0), ("periodic", 2.4)])
def test_contact_forces_add_up_to_zero_after_a_restart(tmp_path, geometry, width):
    """Every contact force has its reaction: summed over all atoms of the settled bed,
    the x force is zero to round-off (the base carries what the mobile grains push)."""
    scene = dataclasses.replace(TINY, geometry=geometry, width=width)
    allfx = _contact_sum_after_restart(tmp_path, scene)
    assert np.all(np.abs(allfx["c_allfx"]) < 1e-9)


def test_a_width_with_double_image_contacts_creates_momentum(tmp_path, monkeypatch):
    """The negative control of the test above: in a 1.3 d periodic width (refused by
    Scene.validate) a grain can touch two images of another, LIGGGHTS's contact history
    (one per partner) is shared between them, and the contact forces no longer cancel."""
    monkeypatch.setattr(Scene, "validate", lambda self: self)
    scene = dataclasses.replace(TINY, geometry="periodic", width=1.3)
    allfx = _contact_sum_after_restart(tmp_path, scene)
    assert np.max(np.abs(allfx["c_allfx"])) > 1e-3


# ---------------------------------------------------------------------------
# parallel and restart

def test_one_and_two_ranks_give_the_same_profile(tmp_path, tiny_bed):
    """The same grains, the column solved once at setup: sums over ranks differ only in order."""
    (tmp_path / "np1").mkdir()
    (tmp_path / "np2").mkdir()
    one, _ = _static_run(tmp_path / "np1", tiny_bed, steps=0)
    two, _ = _static_run(tmp_path / "np2", tiny_bed, nprocs=2, steps=0)
    for k in ("u", "ell", "tau_f", "phi"):
        # round-off of the O(1) volume accumulation, summed in another order: ~1e-13 absolute
        np.testing.assert_allclose(two[k], one[k], rtol=1e-10, atol=1e-11 * np.max(np.abs(one[k])))


@pytest.mark.parametrize("schedule", [{}, {"hold": 5, "offset": "on"}], ids=["every-step", "offset"])
def test_restarted_run_continues_with_the_same_fluid(tmp_path, tiny_bed, schedule):
    """2N steps in one go against N steps, restart file, N more, on the bed at rest, where
    the DEM is trivially the same (a moving bed is not: LIGGGHTS recomputes velocity-dependent
    forces at every setup, so two runs of N steps differ from one of 2N even without restart).
    N = 150 with a fluid solve every 20 steps, so the restart falls in the middle of an
    averaging block; at d u_*/nu = 300 the drag linearisation is still far from converged
    after 15 updates, so a lost or stale state would show.  With the offset (hold 5, 2 ranks)
    the samples fall 5 steps before the multiples of 10, each summed over the ranks without
    waiting: the restart file then holds the sample of step 145, completed before it is
    written, in the open block."""
    zlo = tiny_bed.surface - TINY.column_depth
    common = {"zlo": zlo, "zhi": TINY.box_height, "update": 20, "ustar": 1.5, "nu": 0.005, **schedule}
    nprocs = 2 if schedule else 1
    for d in ("whole", "first", "second"):
        (tmp_path / d).mkdir()
    _run(tmp_path / "whole", "static_bed.in", {**common, "restart_in": str(tiny_bed.restart), "steps": 300,
                                               "profile_every": 150}, nprocs=nprocs)
    _run(tmp_path / "first", "static_bed.in", {**common, "restart_in": str(tiny_bed.restart), "steps": 150,
                                               "profile_every": 150}, nprocs=nprocs)
    _run(tmp_path / "second", "static_bed.in", {**common, "profile_every": 150,
                                                "restart_in": str(tmp_path / "first" / "static_bed.restart"),
                                                "steps": 150}, nprocs=nprocs)
    sw, _, whole = rawio.read_fluid_profiles(tmp_path / "whole" / "static_bed_profile.txt")
    sf, _, first = rawio.read_fluid_profiles(tmp_path / "first" / "static_bed_profile.txt")
    ss, _, again = rawio.read_fluid_profiles(tmp_path / "second" / "static_bed_profile.txt")
    assert list(sw) == [0, 150, 300] and list(ss) == [300]
    # the profile is still changing between 150 and 300 (the test can tell a stale state)
    assert np.max(np.abs(whole["u"][2] - whole["u"][1])) > 1e-4 * np.max(whole["u"][2])
    np.testing.assert_array_equal(first["u"][-1], whole["u"][1])
    np.testing.assert_allclose(again["u"][-1], whole["u"][2], rtol=1e-12)
    np.testing.assert_allclose(again["tau_f"][-1], whole["tau_f"][2], rtol=1e-12, atol=1e-15)


# ---------------------------------------------------------------------------
# errors

@pytest.mark.parametrize("change,message", [
    (("ustar ${ustar}", "ustar ${ustar} foo 1"), "unknown keyword 'foo'"),
    (("density 1.0", "density -1"), "density = -1 is out of range: must be > 0"),
    (("viscosity ${nu}", "viscosity abc"), "keyword viscosity needs a finite number, got 'abc'"),
    (("ustar ${ustar}", ""), "missing required keyword ustar"),
    (("zhi ${height}", "zhi -1"), "zhi = -1 must be above zlo = 0"),
    (("dz ${dz}", "dz 0"), "dz = 0 is out of range: must be > 0"),
    (("stretch ${stretch}", "stretch 3"), "stretch = 3 is out of range: must be between 1 and 2"),
    (("mixing ${mixing}", "mixing prandtl"), "keyword mixing takes differential or vandriest, got 'prandtl'"),
    (("mixing ${mixing}", "mixing vandriest -3"), "mixing vandriest RVD = -3 is out of range"),
    (("buoyancy off", "buoyancy maybe"), "keyword buoyancy takes on or off, got 'maybe'"),
    (("buoyancy off", "buoyancy off update 15 sample 10"), "update = 15 must be a multiple of sample = 10"),
    (("buoyancy off", "buoyancy off window 0.5"), "window = 0.5 is out of range: must be >= 1"),
    (("buoyancy off", "buoyancy off hold 3"), "sample = 10 must be a multiple of hold = 3"),
    (("buoyancy off", "buoyancy off hold 0"), "hold = 0 is out of range"),
    (("buoyancy off", "buoyancy off hold 5 forces 5"), "hold = 5 cannot be combined with forces = 5"),
    (("buoyancy off", "buoyancy off hold 10 offset on"), "offset on needs hold > 1 and sample > hold"),
    (("buoyancy off", "buoyancy off offset yes"), "keyword offset takes on or off, got 'yes'"),
    (("buoyancy off", "buoyancy off Rc 0"), "Rc = 0 is out of range: must be > 0"),
    (("buoyancy off", "buoyancy off kappa -0.4"), "kappa = -0.4 is out of range: must be > 0"),
    (("buoyancy off", "buoyancy off cdinf -1"), "cdinf = -1 is out of range: must be >= 0"),
    (("buoyancy off", "buoyancy off dzmax 0.001"), "dzmax = 0.001 must be >= dz = 0.02"),
    (("output ${profile_file} 1", "output ${profile_file}"), "keyword output needs FILE N"),
    (("output ${profile_file} 1", "output ${profile_file} 0"), "output N = 0 is out of range"),
    (("buoyancy off", "buoyancy on"), "buoyancy needs exactly one fix gravity"),
    (("buoyancy off", "buoyancy off moving nosuchgroup"), "keyword moving: no group 'nosuchgroup'"),
    (("output ${profile_file} 1", "output ${profile_file} 1 moving"), "keyword moving needs a group ID"),
])
def test_bad_keyword_is_named_in_the_error(tmp_path, change, message):
    text = decks.render("smooth_wall.in", {"height": 100.0})
    old, new = change
    assert old in text
    (tmp_path / "bad.in").write_text(text.replace(old, new, 1))
    with pytest.raises(engine.LiggghtsError) as info:
        engine.run_deck("bad.in", tmp_path)
    assert "fix rans/column" in str(info.value) and message in str(info.value)


@pytest.mark.parametrize("args,message", [
    ("", "compute transport/grain takes one value: ZCUT (a height)"),
    ("1.0 2.0", "compute transport/grain takes one value: ZCUT (a height)"),
    ("abc", "compute transport/grain: ZCUT must be a finite number, got 'abc'"),
    ("inf", "compute transport/grain: ZCUT must be a finite number, got 'inf'"),
])
def test_bad_compute_transport_grain_is_named_in_the_error(tmp_path, args, message):
    text = decks.render("settling.in", {"steps": 10})
    line = next(ln for ln in text.splitlines() if ln.startswith("run"))
    (tmp_path / "bad.in").write_text(text.replace(line, f"compute g all transport/grain {args}\n{line}", 1))
    with pytest.raises(engine.LiggghtsError) as info:
        engine.run_deck("bad.in", tmp_path)
    assert message in str(info.value)


def test_grain_above_the_column_top_is_an_error(tmp_path):
    text = decks.render("settling.in", {"steps": 10})
    (tmp_path / "bad.in").write_text(text.replace("zhi ${height}", "zhi 30"))
    with pytest.raises(engine.LiggghtsError, match=r"grain 1 at z = 60 is above the column top zhi = 30"):
        engine.run_deck("bad.in", tmp_path)


def test_unphysical_volume_fraction_stops_the_run_and_keeps_the_solver_input(tmp_path):
    """Three grains at one spot in a 1 d x 1 d box: phi > 1 in the slices through their middle.
    The error names the step, the quantity and the height, and the solver's input is
    written so the failure can be replayed from Python."""
    from sedtrans.column import ColumnError, replay_failure
    text = decks.render("settling.in", {"steps": 10, "z0": 5.0, "height": 10.0})
    text = text.replace("block 0 4 0 4 0", "block 0 1 0 1 0").replace("single 2.0 2.0", "single 0.5 0.5")
    line = next(ln for ln in text.splitlines() if ln.startswith("create_atoms"))
    text = text.replace(line, "\n".join([line] * 3)).replace("set             atom 1 ", "set             atom * ")
    (tmp_path / "bad.in").write_text(text)
    with pytest.raises(engine.LiggghtsError) as info:
        engine.run_deck("bad.in", tmp_path)
    msg = str(info.value)
    assert re.search(r"fix rans/column: step 0: phi = 1\.\d+ at z = [45]\.\d+: volume fraction >= 1", msg)
    failure = tmp_path / "rans_column_failure_0.txt"
    assert f"solver input written to {failure.name}" in msg
    with pytest.raises(ColumnError, match="volume fraction >= 1"):
        replay_failure(failure).solve()
