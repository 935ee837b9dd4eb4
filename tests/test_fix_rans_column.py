"""fix rans/column inside LIGGGHTS: the validation scenes of the paper's Sec. II.D
and the fix's own guarantees (parallel, restart, errors)."""
from __future__ import annotations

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

TINY = Scene.from_dict({"density_ratio": 2.0, "shields": 0.3, "length": 12.0, "bed_depth": 6.0, "column_depth": 4.0})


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


def _settling_history(tmp_path, galileo, hold, every=20):
    """vz of a grain settling from rest over 3 t_d, recorded every ``every`` steps (the
    evaluations of holds 10 and 20 included), and the terminal velocity."""
    s = 2.65
    nu = math.sqrt(s - 1.0) / galileo
    w = analysis.terminal_velocity(s, nu)
    t_run, dt = 3.0 * w / (1.0 - 1.0 / s), 1e-3
    height = w * t_run + 6.0
    run_dir = tmp_path / f"hold{hold}"
    run_dir.mkdir()
    _run(run_dir, "settling.in", {"rho_f": units.GRAIN_DENSITY / s, "nu": nu, "dt": dt, "hold": hold,
                                  "sample": 20, "steps": int(t_run / dt) // every * every,
                                  "every": every, "z0": height - 3.0, "height": height})
    _, rec = rawio.read_ave_time(run_dir / "settling_velocity.txt")
    return rec[:, 1], w


@pytest.mark.parametrize("galileo", [1.0, 10.0])
def test_held_force_is_first_order_in_the_hold(tmp_path, galileo):
    """A grain accelerating from rest (a transient of the slip), at holds of 10 and 20
    steps (0.09 and 0.19 t_d at Galileo 1, 0.014 and 0.028 at Galileo 10), against the
    every-step run.  The force held unchanged makes the drag forward Euler with step N dt:
    the largest velocity error is first order in N (doubling N doubles it; measured x2.2 and
    x2.1), and the transient is there to be missed (1.6e-2 w and 2.3e-3 w at N = 10)."""
    ref, w = _settling_history(tmp_path, galileo, 1)
    err = {}
    for hold in (10, 20):
        v, _ = _settling_history(tmp_path, galileo, hold)
        assert v.shape == ref.shape
        err[hold] = np.max(np.abs(v - ref)) / w
    assert 1.7 < err[20] / err[10] < 2.7
    assert err[10] > 1e-3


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
    zlo = bed.surface - TINY.numerics.column_depth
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
    beds = [tiny_bed] + [prepare_bed(TINY.replace(seed=seed), cache=cache) for seed in (2, 3)]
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

#: the fix's global vector (its momentum budget), as the deck's fix ave/time names it
BUDGET = [f"f_fluid[{k}]" for k in range(1, 8)]


def _budget(path):
    """The budget file of static_bed.in read by name: rows of step and the vector's values 1-7
    (row[k] is value k)."""
    steps, cols = rawio.read_ave_time_columns(path, BUDGET)
    return np.column_stack([steps, *(cols[n] for n in BUDGET)])


def _frozen(tmp_path, bed, scene, nprocs=1, **values):
    vals = {"restart_in": str(bed.restart), "zlo": bed.surface - scene.numerics.column_depth, "zhi": scene.box_height,
            "profile_every": 1000, **values}
    _run(tmp_path, "static_bed.in", vals, nprocs=nprocs)
    budget = _budget(tmp_path / "static_bed_budget.txt") if values.get("fluid", 1) else None
    _, allfx = rawio.read_ave_time_columns(tmp_path / "static_bed_allfx.txt", ["c_allfx", "c_basefx"])
    return budget, allfx


@pytest.mark.parametrize("archimedes", ["on", "off"])
def test_frozen_bed_receives_exactly_what_the_fluid_loses(tmp_path, tiny_bed, archimedes):
    """Pairs excluded, so the x force summed over all atoms is the fluid's alone.  After 20
    solves the drag linearisation has converged (a Newton iteration on the drag law) and
    the grains receive A (rho_f u_*^2 - tau_f(zlo)) of the column's own profile."""
    budget, allfx = _frozen(tmp_path, tiny_bed, TINY, steps=2000, pairs=0, archimedes=archimedes)
    step, drag_g, arch_g, drag_c, arch_c, loss = budget[-1, :6]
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
    Archimedes, vector 1 + 2, read on a step between evaluations, with ``budget 95``, as well
    as on one) and the column's loss A (rho_f u_*^2 - tau_f(zlo))."""
    budget, _ = _frozen(tmp_path, tiny_bed, TINY, steps=2000, pairs=0, hold=10, budget_every=95)
    assert budget[-1, 0] == 1995 and budget[-2, 0] == 1900  # between two evaluations, and on one
    for row in budget[-2:]:
        assert row[1] + row[2] == pytest.approx(row[3] + row[4], rel=1e-6)
        assert row[3] + row[4] == pytest.approx(row[5], rel=1e-9)
    budget, allfx = _frozen(tmp_path, tiny_bed, TINY, steps=2000, pairs=0, hold=10, allfx_every=1, allfx_repeat=100)
    last = budget[-1]
    assert last[0] == 2000
    assert allfx["c_allfx"][-1] == pytest.approx(last[1] + last[2], rel=1e-9)
    assert last[5] == pytest.approx(TINY.fluid_density * TINY.shear_velocity**2 * TINY.area, rel=1e-5)
    assert np.all(allfx["c_basefx"] == 0.0)


def test_held_fluid_force_on_moving_grains_is_what_the_fix_reports(tmp_path, tiny_bed):
    """``hold 10`` on grains that move: the bed's grains, pairs excluded and gravity off, are
    set moving by the fluid alone (nve/sphere), so that their velocity changes between two
    evaluations.  The x force summed over every atom by LIGGGHTS (compute reduce) is, at
    each step recorded, the fluid force the fix reports (vector 1 + 2, its own sums): on a
    step between two evaluations (1995) and on one (2000), to round-off.  The column's side
    (vectors 3 + 4 against 5) is its own profile's to the solver tolerance."""
    budget, allfx = _frozen(tmp_path, tiny_bed, TINY, steps=2000, pairs=0, hold=10, integrate=1, gravity=0.0,
                            budget_every=5, allfx_every=5)
    steps = budget[:, 0]
    assert steps[-1] == 2000 and len(allfx["c_allfx"]) == len(steps)
    reported = budget[:, 1] + budget[:, 2]
    np.testing.assert_allclose(allfx["c_allfx"], reported, rtol=1e-10, atol=0.0)
    for row in budget[-2:]:
        assert row[3] + row[4] == pytest.approx(row[5], rel=1e-9)
    # from an evaluation (1990) to the step halfway to the next (1995) the force is held
    # unchanged; the grains did move: the evaluations' forces differ
    held, later, next_ = (reported[steps == k][0] for k in (1990, 1995, 2000))
    assert later == held
    assert abs(next_ - held) > 1e-9 * abs(held)


def test_held_fluid_force_is_kept_through_neighbour_list_builds(tmp_path, tiny_bed):
    """``hold 10`` keeps each grain's force from one evaluation to the next, whatever
    happens in between: on 2 ranks, grains set moving by the fluid alone (pairs excluded,
    gravity off) cross the skin, so the neighbour lists are rebuilt, the fix's grain list
    with them, and grains change rank.  The x force summed over every atom by LIGGGHTS
    (compute reduce, every step) stays that of the last evaluation (a multiple of 10) at
    every step up to the next one, to round-off (the sum's order changes), and is what the
    fix reports (vector 1 + 2, ``budget 1``).  An evaluation forced by a rebuild would change
    it at once: the grains' velocities, and so their drag, change by ~1e-3 over a hold."""
    budget, allfx = _frozen(tmp_path, tiny_bed, TINY, steps=3000, pairs=0, hold=10, integrate=1, gravity=0.0,
                            budget_every=1, allfx_every=1, nprocs=2)
    builds = int(re.search(r"Neighbor list builds = (\d+)", (tmp_path / "log.static_bed").read_text()).group(1))
    assert builds >= 5
    steps, total = budget[:, 0].astype(int), allfx["c_allfx"]
    assert len(total) == len(steps) and steps[-1] == 3000
    np.testing.assert_allclose(total, budget[:, 1] + budget[:, 2], rtol=1e-10, atol=0.0)
    evaluated = dict(zip(steps[steps % 10 == 0], total[steps % 10 == 0]))
    held = steps % 10 != 0
    last = np.array([evaluated[k - k % 10] for k in steps[held]])
    np.testing.assert_allclose(total[held], last, rtol=1e-12, atol=0.0)
    # the grains were accelerating: the force of successive evaluations differs
    changes = np.abs(np.diff(list(evaluated.values()))) / np.abs(list(evaluated.values()))[1:]
    assert np.median(changes) > 1e-6


#: a bed-load segment of static_bed.in: the tiny bed sheared with contacts and time integration
#: (u_* = 1, i.e. Shields 2 on the buoyant weight, so that grains hop and the neighbour lists
#: are rebuilt), buoyancy off and the buoyant weight as gravity (as transport.in has it), so
#: that the fix's grain list leaves the deep bed out
MOVING = {"integrate": 1, "buoyancy": "off", "gravity": 0.5, "ustar": 1.0, "steps": 2700, "update": 90,
          "budget_every": 30, "profile_every": 90}


def _samples_in_own_pass(log_text):
    """The fix's report of the time its samples took in a pass of their own (post_run)."""
    return float(re.search(r"own time by part: .*?samples ([0-9.eE+-]+) s", log_text).group(1))


@pytest.mark.parametrize("hold,sample,offset", [(10, 30, True), (10, 10, False), (1, 30, False), (15, 30, True)])
def test_samples_offset_is_on_exactly_when_hold_exceeds_one_and_is_below_sample(tmp_path, tiny_bed, hold,
                                                                                 sample, offset):
    """The samples offset is automatic: with hold N > 1 and sample > N the samples are taken
    N steps before the multiples of sample, by the evaluations, so that none falls on a solve
    and none needs a pass of its own (the fix's timer of such passes reads exactly 0); without
    it the sample on each solve step (multiples of update = 90) is taken in a pass of its own."""
    _frozen(tmp_path, tiny_bed, TINY, **MOVING, hold=hold, sample=sample)
    own_pass = _samples_in_own_pass((tmp_path / "log.static_bed").read_text())
    assert (own_pass == 0.0) == offset


def test_the_fix_shortcuts_change_no_number(tmp_path, tiny_bed):
    """The fix visits only the grains the column can reach (a list rebuilt with the neighbour
    lists, with the skin as margin), keeps the budget's sums only on the steps they can be
    read on, and takes the fluid's samples between solves in its force pass: exact
    shortcuts.  On 2 ranks (grains change rank and are re-sorted), a bed-load segment gives
    the same fluid profiles, budget, x force on all atoms and restart file (every grain's
    position and velocity), bit for bit, as with ``shortcuts off`` (every grain every step,
    sums every step, samples in their own pass): at every step (hold 1), with the force held
    (hold 10) and with the samples offset (hold 10, sample 30: every sample taken by an
    evaluation and summed over the ranks without waiting)."""
    files = ("static_bed_profile.txt", "static_bed_budget.txt", "static_bed_allfx.txt", "static_bed.restart")
    schedules = {"every_step": {"hold": 1}, "hold": {"hold": 10}, "offset": {"hold": 10, "sample": 30}}
    out = {}
    for name, schedule in schedules.items():
        for shortcuts in ("on", "off"):
            where = tmp_path / f"{name}_{shortcuts}"
            where.mkdir()
            _frozen(where, tiny_bed, TINY, **MOVING, **schedule, shortcuts=shortcuts, nprocs=2)
            log = (where / "log.static_bed").read_text()
            assert ("fix rans/column: shortcuts off, ran without its exact shortcuts" in log) == (shortcuts == "off")
            assert int(re.search(r"Neighbor list builds = (\d+)", log).group(1)) >= 3  # grains re-sorted
            out[name, shortcuts] = {f: (where / f).read_bytes() for f in files}
    for name in schedules:
        for f in files:
            assert out[name, "on"][f] == out[name, "off"][f], f"{name}: {f}"
    budget = _budget(tmp_path / "every_step_on" / "static_bed_budget.txt")
    assert np.count_nonzero(budget[:, 6]) > len(budget) // 2  # a sheared bed: x contact forces on its grains
    # a hold is another scheme, and the offset another schedule of the samples
    assert out["hold", "on"]["static_bed.restart"] != out["every_step", "on"]["static_bed.restart"]
    assert out["offset", "on"]["static_bed_profile.txt"] != out["hold", "on"]["static_bed_profile.txt"]


def _contact_sum_after_restart(tmp_path, scene):
    bed = prepare_bed(scene, cache=tmp_path / "cache")
    _, allfx = _frozen(tmp_path, bed, scene, steps=200, fluid=0)
    return allfx


@pytest.mark.parametrize("geometry,width", [("planar", 1.0), ("periodic", 2.4)])
def test_contact_forces_add_up_to_zero_after_a_restart(tmp_path, geometry, width):
    """Every contact force has its reaction: summed over all atoms of the settled bed,
    the x force is zero to round-off (the base carries what the mobile grains push)."""
    scene = TINY.replace(geometry=geometry, width=width)
    allfx = _contact_sum_after_restart(tmp_path, scene)
    assert np.all(np.abs(allfx["c_allfx"]) < 1e-9)


def test_a_width_with_double_image_contacts_creates_momentum(tmp_path, monkeypatch):
    """The negative control of the test above: in a 1.3 d periodic width (refused by
    Scene.validate) a grain can touch two images of another, LIGGGHTS's contact history
    (one per partner) is shared between them, and the contact forces no longer cancel."""
    monkeypatch.setattr(Scene, "validate", lambda self: self)
    scene = TINY.replace(geometry="periodic", width=1.3)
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


@pytest.mark.parametrize("schedule", [{}, {"hold": 5}], ids=["every-step", "offset"])
def test_restarted_run_continues_with_the_same_fluid(tmp_path, tiny_bed, schedule):
    """2N steps in one go against N steps, restart file, N more, on the bed at rest, where
    the DEM is trivially the same (a moving bed is not: LIGGGHTS recomputes velocity-dependent
    forces at every setup, so two runs of N steps differ from one of 2N even without restart).
    N = 150 with a fluid solve every 20 steps, so the restart falls in the middle of an
    averaging block; at d u_*/nu = 300 the drag linearisation is still far from converged
    after 15 updates, so a lost or stale state would show.  With hold 5 (sample 10: the
    samples offset, on 2 ranks) the samples fall 5 steps before the multiples of 10, each
    summed over the ranks without waiting: the restart file then holds the sample of step
    145, completed before it is written, in the open block."""
    zlo = tiny_bed.surface - TINY.numerics.column_depth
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
    (("buoyancy off", "buoyancy off hold 2.5"), "hold = 2.5 is not a whole number"),
    (("buoyancy off", "buoyancy off forces 5"), "keyword forces was retired: the fluid at each grain is computed"),
    (("buoyancy off", "buoyancy off follow 1e-3"), "keyword follow was retired: the fluid at each grain is"),
    (("buoyancy off", "buoyancy off hold 5 holdlinear on"), "keyword holdlinear was retired: a held force is held"),
    (("buoyancy off", "buoyancy off hold 5 offset on"), "keyword offset was retired: the samples offset is automatic"),
    (("buoyancy off", "buoyancy off budget budget.txt 10"), "keyword budget takes N, the steps between"),
    (("buoyancy off", "buoyancy off budget 0"), "budget = 0 is out of range: must be >= 1"),
    (("buoyancy off", "buoyancy off shortcuts maybe"), "keyword shortcuts takes on or off, got 'maybe'"),
    (("buoyancy off", "buoyancy off Rc 0"), "Rc = 0 is out of range: must be > 0"),
    (("buoyancy off", "buoyancy off kappa -0.4"), "kappa = -0.4 is out of range: must be > 0"),
    (("buoyancy off", "buoyancy off cdinf -1"), "cdinf = -1 is out of range: must be >= 0"),
    (("buoyancy off", "buoyancy off dzmax 0.001"), "dzmax = 0.001 must be >= dz = 0.02"),
    (("output ${profile_file} 1", "output ${profile_file}"), "keyword output needs FILE N"),
    (("output ${profile_file} 1", "output ${profile_file} 0"), "output N = 0 is out of range"),
    (("buoyancy off", "buoyancy on"), "buoyancy needs exactly one fix gravity"),
    (("buoyancy off", "buoyancy off moving nosuchgroup"), "keyword moving: no group 'nosuchgroup'"),
    (("output ${profile_file} 1", "output ${profile_file} 1 moving"), "keyword moving needs a group ID"),
    (("buoyancy off", "buoyancy off fluctuations maybe"), "keyword fluctuations takes off or on SEED, got 'maybe'"),
    (("output ${profile_file} 1", "output ${profile_file} 1 fluctuations"), "keyword fluctuations needs off or on SEED"),
    (("output ${profile_file} 1", "output ${profile_file} 1 fluctuations on"), "keyword fluctuations on needs SEED"),
    (("buoyancy off", "buoyancy off fluctuations on -3"), "SEED = '-3' is not a whole number in [0, 2^64)"),
    (("buoyancy off", "buoyancy off fluctuations on 1.5"), "SEED = '1.5' is not a whole number in [0, 2^64)"),
    (("buoyancy off", "buoyancy off fluctuations on 99999999999999999999"), "SEED = '99999999999999999999' is not"),
    (("buoyancy off", "buoyancy off fluctuations on 1 sigma_z 0"), "sigma_z = 0 is out of range: must be > 0"),
    (("buoyancy off", "buoyancy off sigma_x 0.5"), "sigma_x sigma_z = 0.5 x 1.27 = 0.635 is out of range"),
    (("buoyancy off", "buoyancy off schmidt abc"), "keyword schmidt needs a finite number, got 'abc'"),
    (("buoyancy off", "buoyancy off lid 150"), "lid = 150 is out of range: must be above zlo = 0 and at most zhi = 100"),
    (("buoyancy off", "buoyancy off lid 0"), "lid = 0 is out of range: must be above zlo = 0"),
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
    with pytest.raises(engine.LiggghtsError, match=r"grain 1 at z = 60 is above the column top zhi = 30 "
                                                  r"\(keyword lid keeps the grains below a height\)"):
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


# ---------------------------------------------------------------------------
# the fix's option rules, written once in the solver library (rans_column::check_fix_options)

@pytest.fixture(scope="module")
def solver_lib():
    """The solver library's C API, bare (ctypes), as any caller sees it."""
    import ctypes
    from sedtrans.paths import solver_library
    lib = ctypes.CDLL(str(solver_library()))
    lib.rc_check_fix_options.argtypes = [ctypes.c_int] * 3 + [ctypes.c_double, ctypes.c_char_p, ctypes.c_int]
    lib.rc_check_fix_options.restype = ctypes.c_int
    for name in ("rc_state_part_name", "rc_state_part_doc", "rc_fix_default_name", "rc_fix_default_keyword",
                 "rc_param_keyword"):
        getattr(lib, name).argtypes, getattr(lib, name).restype = [ctypes.c_int], ctypes.c_char_p
    lib.rc_fix_default_value.argtypes, lib.rc_fix_default_value.restype = [ctypes.c_int], ctypes.c_double
    return lib


def _rules(lib, update, sample, hold, window, length=512):
    import ctypes
    buf = ctypes.create_string_buffer(b"x" * (length + 8))  # bytes past length must stay untouched
    code = lib.rc_check_fix_options(update, sample, hold, window, buf, length)
    return code, buf.value.decode(), buf.raw[length:length + 8]


@pytest.mark.parametrize("update,sample,hold,window", [(100, 10, 1, 1.0), (90, 30, 15, 1.0), (90, 90, 90, 2.5),
                                                        (1, 1, 1, 1.0)])
def test_valid_fix_options_pass_the_rules(solver_lib, update, sample, hold, window):
    assert _rules(solver_lib, update, sample, hold, window)[:2] == (0, "")


@pytest.mark.parametrize("update,sample,hold,window,message", [
    (0, 10, 1, 1.0, "update = 0 is out of range: must be >= 1"),
    (100, -3, 1, 1.0, "sample = -3 is out of range: must be >= 1"),
    (100, 10, 0, 1.0, "hold = 0 is out of range: must be >= 1"),
    (100, 7, 1, 1.0, "update = 100 must be a multiple of sample = 7 (every block between two solves holds the "
                     "same samples)"),
    (90, 30, 20, 1.0, "sample = 30 must be a multiple of hold = 20 (the samples are taken by the evaluations of "
                      "the force)"),
    (100, 10, 1, 0.5, "window = 0.5 is out of range: must be >= 1 (a block's weight is 1/window)"),
    (100, 10, 1, float("nan"), "window = nan is out of range: must be >= 1"),
])
def test_each_fix_option_rule_names_keyword_value_and_rule(solver_lib, update, sample, hold, window, message):
    code, text, _ = _rules(solver_lib, update, sample, hold, window)
    assert code == 1 and text.startswith(message)


def test_fix_option_message_is_truncated_to_its_buffer(solver_lib):
    code, text, past = _rules(solver_lib, 100, 7, 1, 1.0, length=16)
    assert code == 1 and text == "update = 100 mu"  # 15 characters and the NUL
    assert past == b"x" * 8


def test_fix_reports_the_rules_of_the_solver_library(tmp_path, solver_lib):
    """The fix's parse stops on the message of the library's rules, word for word."""
    _, expected, _ = _rules(solver_lib, 90, 30, 20, 1.0)
    text = decks.render("smooth_wall.in", {"height": 100.0})
    (tmp_path / "bad.in").write_text(text.replace("buoyancy off", "buoyancy off update 90 sample 30 hold 20", 1))
    with pytest.raises(engine.LiggghtsError) as info:
        engine.run_deck("bad.in", tmp_path)
    assert f"fix rans/column: {expected}" in str(info.value)


# ---------------------------------------------------------------------------
# the fix's page (fix_rans_column/README.md) against the code's tables

def _readme_section(title):
    from sedtrans.paths import repo_root
    text = (repo_root() / "fix_rans_column" / "README.md").read_text()
    start = text.index(title)
    return text[start:text.index("\n## ", start + len(title))] if "\n## " in text[start + len(title):] else text[start:]


def test_readme_default_lists_every_keyword_default_of_the_tables(solver_lib):
    """Every keyword of RANS_COLUMN_REAL_PARAMS with a default and of RANS_COLUMN_FIX_DEFAULTS
    appears in the page's Default section as ``keyword = value``."""
    import ctypes
    default = " ".join(_readme_section("## Default").split())
    expected = {}
    for i in range(solver_lib.rc_fix_default_count()):
        keyword = solver_lib.rc_fix_default_keyword(i).decode()
        if keyword:
            expected[keyword] = solver_lib.rc_fix_default_value(i)
    n = solver_lib.rc_param_count()
    values = (ctypes.c_double * n)()
    solver_lib.rc_default_params(values)
    for i in range(n):
        keyword = solver_lib.rc_param_keyword(i).decode()
        # one-word keywords with a default (mixing and archimedes are switches: named in words)
        if keyword and " " not in keyword and not solver_lib.rc_param_required(i) and \
                keyword not in ("mixing", "archimedes"):
            expected[keyword] = values[i]
    assert {"update", "sample", "hold", "window", "dzfraction", "stretch", "kappa", "Rc", "cdinf", "Ruc"} <= set(expected)
    for keyword, value in expected.items():
        assert f"{keyword} = {value:g}" in default, keyword


def test_readme_restart_list_is_what_the_fix_writes(solver_lib):
    """The Restart list of the page is the fluid state the restart file keeps, part by part
    in its order, with the solver's own words (Column::state_parts, which pack_state writes)."""
    section = _readme_section("**Restart.**")
    listed = re.findall(r"^\* `([^`]+)`: (.*)$", section, flags=re.M)
    parts = [(solver_lib.rc_state_part_name(i).decode(), solver_lib.rc_state_part_doc(i).decode())
             for i in range(solver_lib.rc_state_part_count())]
    assert len(parts) > 10 and listed == parts


def test_readme_restart_section_names_every_keyword():
    """Every keyword of the Syntax section is named in the Restart paragraph (from the new fix
    command, or overridden by the stored grid), and none of the retired ones is documented."""
    syntax = _readme_section("## Syntax")
    keywords = set(re.findall(r"^ *\* `([a-zA-Z]+)[ `]", syntax, flags=re.M))
    assert {"density", "update", "sample", "hold", "window", "moving", "budget", "shortcuts", "output"} <= keywords
    assert not keywords & {"forces", "follow", "holdlinear", "offset"}
    restart = _readme_section("**Restart.**")
    for keyword in keywords:
        assert f"`{keyword}`" in restart, keyword
