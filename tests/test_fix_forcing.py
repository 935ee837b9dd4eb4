"""Unsteady forcing (a schedule of u_*) and the fluid's inertia in fix rans/column.

The schedule's forms and their validation (sedtrans.forcing, the solver's Forcing through
the C API), the setter of u_* on a live column, and in LIGGGHTS: a step of u_* seen at the
first solve after it, a restart mid-schedule (with inertia) continuing as the run without
it, and a spin-up with inertia on a frozen bed matching sedtrans.unsteady step by step, with
its momentum budget on both sides."""
from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest

from sedtrans import decks, engine, forcing, rawio
from sedtrans.column import ColumnError, ColumnGrid, ColumnParams, drag_linearised
from sedtrans.deckvalues import fluid_values
from sedtrans.scene import Scene, SceneError
from sedtrans.unsteady import UnsteadyColumn

from test_fix_rans_column import TINY, tiny_bed  # noqa: F401  (the session's bed fixture)

S = 2.0  # u_* = sqrt(Theta (s - 1)) = sqrt(Theta) (Eq. 27)


# ---------------------------------------------------------------------------
# the schedule and its validation (no engine)

@pytest.mark.parametrize("spec,t,theta", [
    ("", [0.0, 1e3], [0.3, 0.3]),
    ("step 5 0.5", [4.999, 5.0, 9.0], [0.3, 0.5, 0.5]),
    ("ramp 2 6 0.5", [1.0, 2.0, 3.0, 6.0, 7.0], [0.3, 0.3, 0.35, 0.5, 0.5]),  # Theta linear in t
    ("periodic 8 0.5", [0.0, 2.0, 6.0], [0.3, 0.45, 0.15]),
    ("periodic 8 0.5 1.5707963267948966", [0.0], [0.45]),
    ("table 0 0.1 10 0.2 10 0.4 20 0.0", [-1.0, 5.0, 10.0, 15.0, 30.0], [0.1, 0.15, 0.4, 0.2, 0.0]),
])
def test_schedule_gives_the_shields_number_of_its_form(spec, t, theta):
    """The fix's own u_*(t) (rc_forcing_ustar), read back as Theta: u_*^2 is interpolated, so a
    ramp in Theta is linear to round-off; a jump holds from its time on."""
    np.testing.assert_allclose(forcing.shields_at(spec, S, 0.3, np.array(t)), theta, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("spec,message", [
    ("gust 1 2", "forcing kind 'gust' is not one of"),
    ("step 5", "step takes T THETA, got 1 numbers"),
    ("step 5 x", "every argument of step (T THETA) must be a number"),
    ("step 5 -0.1", "Shields number -0.1 (point 2) must be >= 0"),
    ("ramp 6 2 0.5", "T1 = 2 must be after T0 = 6"),
    ("periodic 0 0.5", "PERIOD = 0 must be > 0"),
    ("periodic 10 1.5", "AMPLITUDE = 1.5 must be in [0, 1]"),
    ("table 0 0.1 5", "table takes pairs"),
    ("table 0 0.1 5 0.2 4 0.3", "t3 = 4 is before t2 = 5"),
    ("table 0 0.1 5 0.2 5 0.3 5 0.4", "t4 = 5: at most two points at one time"),
    ("step inf 0.3", "inf is not a finite number"),
])
def test_bad_forcing_is_refused_by_the_scene_naming_its_value(spec, message):
    with pytest.raises(SceneError) as info:
        TINY.replace(forcing=spec).validate()
    assert "forcing" in str(info.value) and message in str(info.value)


@pytest.mark.parametrize("kind,values,message", [
    (1, [0.0, 1.0, -1.0, 2.0], "point 2: t = -1 is below the time before it, 0"),
    (1, [0.0, -0.5], "point 1: u_* = -0.5 is out of range"),
    (2, [0.0, 0.5, 0.0], "period = 0 is out of range: must be > 0"),
    (2, [1.0, 1.5, 0.0], "amplitude = 1.5 is out of range: must be between 0 and 1"),
])
def test_the_solver_refuses_a_bad_schedule_naming_the_value(kind, values, message):
    """The fix's own check (Forcing::table, Forcing::periodic), through the C API."""
    v, t, out = np.array(values), np.zeros(1), np.zeros(1)
    err = ctypes.create_string_buffer(512)
    P = ctypes.POINTER(ctypes.c_double)
    assert forcing._lib().rc_forcing_ustar(kind, len(v), v.ctypes.data_as(P), 1.0, 1, t.ctypes.data_as(P),
                                           out.ctypes.data_as(P), err, 512) == 1
    assert message in err.value.decode()


def test_forcing_is_rendered_as_the_fix_schedule_and_steady_as_before():
    steady = fluid_values(TINY)
    assert steady["fluid_schedule"] == [] and steady["fluid_inertia"] == "off"
    ramp = fluid_values(TINY.replace(forcing="ramp 2 6 0.5", fluid_inertia=True))
    words = ramp["fluid_schedule"]
    assert words[:3] == ["schedule", "table", "2"] and ramp["fluid_inertia"] == "on"
    np.testing.assert_allclose([float(w) for w in words[3:]], [2.0, math.sqrt(0.3), 6.0, math.sqrt(0.5)],
                               rtol=1e-15)
    # the default adds nothing to a run's identity: every earlier key stays
    assert TINY.replace(forcing="", fluid_inertia=False).key() == TINY.key()
    assert TINY.replace(forcing="step 5 0.5").key() != TINY.key()
    assert TINY.replace(fluid_inertia=True).key() != TINY.key()


def test_set_ustar_on_a_live_column_gives_the_fresh_columns_profile():
    """Column::set_ustar: a column solved at u_* = 1, set to 2 and solved again, is the column
    made at 2 to the solve's fixed-point tolerance (the iteration starts from another profile),
    and its budget's loss uses the new u_*."""
    grid = ColumnGrid(0.0, 200.0, 0.05, 2.0, 1.05)
    live = UnsteadyColumn(ColumnParams(rho=1.0, nu=1.0, ustar=1.0), grid)
    live.solve()
    forcing.set_ustar(live, 2.0)
    got = live.solve()
    ref = UnsteadyColumn(ColumnParams(rho=1.0, nu=1.0, ustar=2.0), grid).solve()
    np.testing.assert_allclose(got.u, ref.u, rtol=1e-9)
    assert got.tau_f[-1] == pytest.approx(4.0, rel=1e-14)
    assert live.momentum_budget()["loss"] == pytest.approx(4.0 - got.tau_f[0], rel=1e-12)
    with pytest.raises(ColumnError, match=r"ustar = -1 is out of range: must be >= 0"):
        forcing.set_ustar(live, -1.0)


# ---------------------------------------------------------------------------
# in LIGGGHTS (the frozen bed of test_fix_rans_column: grains at rest, pairs excluded)

BUDGET = [f"f_fluid[{k}]" for k in range(1, 10)]


def _static(tmp_path, bed, steps, extra, **values):
    vals = {"restart_in": str(bed.restart), "zlo": bed.surface - TINY.numerics.column_depth, "zhi": TINY.box_height,
            "steps": steps, "update": 20, "budget_every": 20, "profile_every": 20, "pairs": 0,
            "fluid_extra": extra, **values}
    decks.write_deck(tmp_path / "static_bed.in", "static_bed.in", vals)
    engine.run_deck("static_bed.in", tmp_path, log_name="log.static_bed")
    steps_p, _, prof = rawio.read_fluid_profiles(tmp_path / "static_bed_profile.txt")
    bsteps, cols = rawio.read_ave_time_columns(tmp_path / "static_bed_budget.txt", BUDGET)
    _, allfx = rawio.read_ave_time_columns(tmp_path / "static_bed_allfx.txt", ["c_allfx"])
    return np.asarray(steps_p), prof, np.asarray(bsteps), cols, allfx["c_allfx"]


@pytest.mark.slow
def test_step_in_ustar_is_seen_at_the_first_solve_after_it(tmp_path, tiny_bed):
    """A step of Theta from 0.3 to 0.5 at t = 50.5 dt on a bed whose fix starts at step 0:
    the solve of step 40 still imposes rho_f u_*^2 at 0.3, the solve of step 60 at 0.5 (the
    column's top stress), and the budget's vector 9 says which u_* was applied."""
    dt = 6.2901e-4
    words = forcing.fix_keywords(f"step {50.5 * dt!r} 0.5", S, 0.3)
    steps, prof, bsteps, cols, _ = _static(tmp_path, tiny_bed, 100, words, ustar=math.sqrt(0.3), dt=dt)
    rho = TINY.fluid_density
    top = {int(s): prof["tau_f"][i][-1] for i, s in enumerate(steps)}
    assert top[40] == pytest.approx(rho * 0.3, rel=1e-12)
    assert top[60] == pytest.approx(rho * 0.5, rel=1e-12)
    applied = dict(zip(bsteps.astype(int), cols["f_fluid[9]"]))
    assert applied[40] == pytest.approx(math.sqrt(0.3), rel=1e-15)
    assert applied[60] == pytest.approx(math.sqrt(0.5), rel=1e-15)


@pytest.mark.slow
def test_restart_mid_schedule_with_inertia_continues_bit_for_bit(tmp_path, tiny_bed):
    """300 steps in one go against 150, a restart file and 150 more, with a ramp of Theta over
    steps 100-250 (the restart in its middle) and inertia on: the restarted fix keeps its clock
    and the last step's inertia, so the profiles at step 300 are the same numbers."""
    dt = 6.2901e-4
    words = forcing.fix_keywords(f"ramp {100 * dt!r} {250 * dt!r} 0.6", S, 0.3) + ["inertia", "on"]
    common = dict(ustar=math.sqrt(0.3), dt=dt, nu=0.005, profile_every=150, budget_every=150)
    for d in ("whole", "first", "second"):
        (tmp_path / d).mkdir()
    _, whole, *_ = _static(tmp_path / "whole", tiny_bed, 300, words, **common)
    _, first, *_ = _static(tmp_path / "first", tiny_bed, 150, words, **common)

    class Restart:  # the first segment's restart file as the second's bed
        restart = tmp_path / "first" / "static_bed.restart"
        surface = tiny_bed.surface

    _, again, *_ = _static(tmp_path / "second", Restart, 150, words, **common)
    np.testing.assert_array_equal(first["u"][-1], whole["u"][1])
    assert np.max(np.abs(whole["u"][2] - whole["u"][1])) > 1e-3 * np.max(whole["u"][2])  # still changing
    for k in ("u", "tau_f", "tau_p"):
        np.testing.assert_array_equal(again[k][-1], whole[k][2])


@pytest.mark.slow
def test_inertia_spin_up_on_a_frozen_bed_matches_the_python_column_and_closes_its_budget(tmp_path, tiny_bed):
    """Fluid at rest (u_* = 0 at the setup solve), then Theta = 0.3 from t = dt/2 on, with
    inertia: each solve a backward-Euler step of 20 dt.  sedtrans.unsteady, given the same
    grains (drag re-linearised at each solve's start profile, as the fix's samples do), gives
    the same profiles (two builds of one solver: round-off).  Both sides of the budget: the x
    force summed over every atom by LIGGGHTS (pairs excluded: the fluid's alone) is what the
    fix says it gave (1 + 2); the column's loss is its drag, Archimedes and inertia (5 = 3 + 4
    + 8); the inertia is A times the Python column's momentum change over the step."""
    dt, update, n = 6.2901e-4, 20, 12
    u1 = math.sqrt(0.3)
    words = ["schedule", "table", "2", repr(0.5 * dt), "0", repr(0.5 * dt), repr(u1), "inertia", "on"]
    steps, prof, bsteps, cols, allfx = _static(tmp_path, tiny_bed, n * update, words, ustar=u1, dt=dt)
    assert list(steps) == [update * k for k in range(n + 1)]
    # the Python column, the same grains and grid
    g = tiny_bed.grains()
    area = TINY.length * TINY.width
    params = ColumnParams(rho=TINY.fluid_density, nu=TINY.viscosity, ustar=0.0, bed_average=float(np.mean(2 * g["radius"])))
    col = UnsteadyColumn.from_nodes(params, prof["z"][0])
    inside = g["z"] > col.z[0]
    momentum = []
    for k in range(n + 1):
        ug = np.where(inside, col.velocity(g["z"]), 0.0)
        beta, force = drag_linearised(params, 2 * g["radius"], ug)
        col.add_grains(g["z"], g["radius"], np.where(inside, beta, 0.0), np.where(inside, force, 0.0))
        col.end_sample(area)
        col.end_block(1.0)
        if k == 0:
            p = col.solve()
        else:
            forcing.set_ustar(col, u1)
            p = col.step(update * dt)
        momentum.append(col.fluid_momentum())
        np.testing.assert_allclose(prof["u"][k], p.u, rtol=1e-8, atol=1e-12 * u1 * 30)
    T = TINY.fluid_density * u1**2 * area
    drag_g, arch_g, drag_c, arch_c, loss, inertia = (cols[f"f_fluid[{j}]"] for j in (1, 2, 3, 4, 5, 8))
    assert inertia[1] > 0.5 * T  # just after the step the fluid itself takes most of the stress
    np.testing.assert_allclose(allfx, drag_g + arch_g, rtol=1e-9, atol=1e-12 * T)
    np.testing.assert_allclose(drag_c + arch_c + inertia, loss, rtol=1e-9, atol=1e-12 * T)
    np.testing.assert_allclose(inertia[1:], area * np.diff(momentum) / (update * dt), rtol=1e-6, atol=1e-9 * T)
    assert cols["f_fluid[8]"][0] == 0.0  # the setup solve: steady


@pytest.mark.slow
@pytest.mark.parametrize("words,message", [
    ("schedule table 2 0 0.5 -1 0.6", "schedule: point 2: t = -1 is below the time before it, 0"),
    ("schedule table 2 0 0.5 1 x", "keyword schedule table u_* needs a finite number, got 'x'"),
    ("schedule table 1 0 -0.5", "schedule: point 1: u_* = -0.5 is out of range"),
    ("schedule periodic 10 2 0", "schedule: amplitude = 2 is out of range: must be between 0 and 1"),
    ("schedule periodic 10 x 0", "keyword schedule periodic AMPLITUDE needs a finite number, got 'x'"),
    ("schedule gust 1", "keyword schedule takes steady, table or periodic, got 'gust'"),
    ("inertia maybe", "keyword inertia takes on or off, got 'maybe'"),
])
def test_bad_schedule_or_inertia_keyword_is_named_by_the_fix(tmp_path, words, message):
    text = decks.render("smooth_wall.in", {"height": 100.0})
    assert "buoyancy off" in text
    (tmp_path / "bad.in").write_text(text.replace("buoyancy off", f"buoyancy off {words}", 1))
    with pytest.raises(engine.LiggghtsError) as info:
        engine.run_deck("bad.in", tmp_path)
    assert "fix rans/column" in str(info.value) and message in str(info.value)
