"""The short stability campaign: a handful of the hardest corners of tools/stress.py,
run for real, and the measures and scene rules the map rests on."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import stress
from sedtrans.scene import HOLD_FRACTION, SUPPORTED_RANGE, Scene, SceneError


@pytest.fixture(scope="module")
def quick_map(tmp_path_factory, cache):
    out = tmp_path_factory.mktemp("stress")
    by_name = {c.name: c for c in stress.CASES}
    rows = stress.run_campaign(out, [by_name[n] for n in stress.QUICK_CASES], cores=2, cache=cache, log=lambda s: None)
    return out, {r["case"]: r for r in rows}


#: the far corners: light grains whose fluid is solved 1000 steps (35 drag relaxation times)
#: apart, warned about (their exchange holds only on time average, so the exchange check is
#: not theirs), and a hold of 100 steps beyond the rule Scene.validate refuses it by
FAR = ("light_update1000", "hold100_unguarded")
INSIDE = [n for n in stress.QUICK_CASES if n not in FAR]


@pytest.mark.slow
@pytest.mark.parametrize("name", INSIDE)
def test_a_corner_inside_the_range_passes_every_check(quick_map, name):
    row = quick_map[1][name]
    assert row["status"] == "ok", row["message"]
    failed = [k for k, v in row["checks"].items() if v is False]
    assert not failed, {k: row["measures"].get(k) for k in row["measures"]}


@pytest.mark.slow
def test_the_bed_stays_at_rest_in_a_still_fluid(quick_map):
    row = quick_map[1]["shields0"]
    assert row["checks"]["at_rest"] is True
    assert row["measures"]["ke_probe_max"] < stress.REST_KE
    assert abs(row["measures"]["fluid_force_grains"]) < 1e-4


@pytest.mark.slow
def test_momentum_budget_holds_to_round_off_at_the_corners(quick_map):
    for name in INSIDE:
        m = quick_map[1][name]["measures"]
        theta = next(c for c in stress.CASES if c.name == name).scene().shields
        assert m["stress_sum_error"] <= 1e-8 * max(theta, 1e-3), name


@pytest.mark.slow
@pytest.mark.parametrize("name", FAR)
def test_a_far_corner_stays_stable(quick_map, name):
    """Fluid solves 35 drag relaxation times apart (the drag still evaluated every step with
    the grain's velocity), and the whole fluid force held for 100 steps, 0.43 t_d in bed load
    (beyond Scene.validate's 0.1 t_d, within forward Euler's 2 t_d): the run stays finite, in
    the box, without overlaps."""
    row = quick_map[1][name]
    assert row["status"] == "ok", row["message"]
    for check in ("finite", "left_box", "tunnel", "overlap"):
        assert row["checks"][check] is True, check


@pytest.mark.slow
def test_an_unguarded_case_runs_what_the_rules_refuse(quick_map):
    """hold100_unguarded is refused by Scene.validate, ran with the rules lifted, and the
    rules are back afterwards."""
    case = next(c for c in stress.CASES if c.name == "hold100_unguarded")
    with pytest.raises(SceneError, match=r"^fluid_hold = "):
        case.scene().validate()
    row = quick_map[1]["hold100_unguarded"]
    assert row["status"] == "ok" and row["hold_time"] == pytest.approx(100 * case.scene().resolved.timestep)


@pytest.mark.slow
def test_the_campaign_resumes_without_running_again(quick_map, cache):
    out, rows = quick_map
    by_name = {c.name: c for c in stress.CASES}
    again = stress.run_case(by_name["base"], out, cache)
    assert again["seconds"] == rows["base"]["seconds"]


@pytest.mark.slow
def test_the_table_and_map_are_written(quick_map, tmp_path):
    rows = list(quick_map[1].values())
    table = stress.write_table(rows, tmp_path / "stress.csv")
    lines = table.read_text().splitlines()
    assert lines[0].startswith("case,axis,status,check_finite") and len(lines) == len(rows) + 1
    png = stress.plot_map(rows, tmp_path / "stress_map.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("series,expected", [
    (np.sin(np.linspace(0, 3, 200)), 0.0), (np.random.default_rng(1).normal(size=20000), 1.0),
    ((-1.0) ** np.arange(200), 2.0)])
def test_alternation_is_zero_for_slow_one_for_white_two_for_zigzag(series, expected):
    assert stress.alternation(series) == pytest.approx(expected, abs=0.03)


def test_overlap_is_found_across_the_periodic_boundary():
    frames = {"step": np.array([0]), "type": np.array([[1, 1, 2]]), "radius": np.array([[0.5, 0.5, 0.5]]),
              "x": np.array([[0.2, 11.9, 5.0]]), "y": np.full((1, 3), 0.5), "z": np.array([[3.0, 3.0, 0.5]])}
    pair, floor = stress.max_overlap(frames, 12.0, 1.0, periodic_y=False)
    assert pair == pytest.approx(0.7, abs=1e-12)  # centres 0.3 apart across x = 0
    assert floor == 0.0


def test_a_time_step_beyond_the_drag_time_is_refused():
    """The drag is explicit in the grain velocity from one step to the next: a step beyond
    HOLD_FRACTION x the drag relaxation time is refused, naming steps_per_contact."""
    viscous = Scene.from_dict({"density_ratio": 1.1, "shields": 0.3, "reynolds": 0.05, "steps_per_contact": 10.0})
    assert viscous.resolved.timestep > HOLD_FRACTION * stress.drag_relaxation_time(viscous)
    with pytest.raises(SceneError, match=r"^steps_per_contact = 10.0 is out of range: the time step"):
        viscous.validate()


@pytest.mark.parametrize("name", sorted(SUPPORTED_RANGE))
def test_a_scene_outside_the_supported_range_is_warned_about_with_the_reason(name):
    lo, hi, why = SUPPORTED_RANGE[name]
    values = {"density_ratio": 2.0, "shields": 0.3, name: hi * 2}
    if name == "polydispersity":
        values.update(polydispersity=0.45, width=1.2)
    if name == "density_ratio":  # a gentle flow, so that u_* stays in range
        values["shields"] = 0.001
    if name == "shear_velocity":  # u_* = sqrt(Theta (s - 1)), Eq. 27
        values = {"density_ratio": 2000.0, "shields": (2 * hi) ** 2 / 1999.0}
    with pytest.warns(UserWarning, match=rf"^{name} = .* is outside the supported range"):
        Scene(**values).validate()


def test_the_skips_at_a_high_shields_number_are_warned_about():
    """Above SKIPS_MAX_SHIELDS fewer than SKIPS_STEPS_PER_CONTACT steps per contact cost the
    exchange a few per cent of Theta (make stress at Theta = 3): warned about, naming the
    Shields number and the steps per contact, with the hold or without; not at
    SKIPS_STEPS_PER_CONTACT steps, nor at SKIPS_MAX_SHIELDS itself."""
    from sedtrans.scene import SKIPS_MAX_SHIELDS, SKIPS_STEPS_PER_CONTACT
    text = (rf"^shields = 3 with steps_per_contact = 15: above Theta = {SKIPS_MAX_SHIELDS:g} fewer than "
            rf"{SKIPS_STEPS_PER_CONTACT:g} steps per contact cost the grain-fluid exchange a few per cent of Theta")
    steep = Scene(density_ratio=2.0, shields=3.0)
    for scene in (steep, steep.replace(fluid_hold=1)):
        with pytest.warns(UserWarning, match=text):
            scene.validate()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        steep.replace(steps_per_contact=SKIPS_STEPS_PER_CONTACT).validate()
        Scene(density_ratio=2.0, shields=SKIPS_MAX_SHIELDS).validate()


def test_the_default_scene_is_inside_the_supported_range():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Scene(density_ratio=2.0, shields=0.3).validate()
        Scene(density_ratio=2000.0, shields=0.05).validate()
    assert math.isfinite(stress.drag_relaxation_time(Scene(density_ratio=2.0, shields=0.3)))


def test_the_tool_runs_as_a_script_and_lists_its_cases(repo):
    import subprocess
    import sys
    res = subprocess.run([sys.executable, "tools/stress.py", "list", "--only", "base,grid_dz1.5"], cwd=repo,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert [ln.split()[0] for ln in lines] == ["base", "grid_dz1.5"] and lines[1].endswith("dz 1.5 dzmax 1.5")
    res = subprocess.run([sys.executable, "tools/stress.py", "list", "--only", "nosuchcase"], cwd=repo,
                         capture_output=True, text=True)
    assert res.returncode == 2 and "unknown case 'nosuchcase'" in res.stderr



@pytest.mark.parametrize("name, end, largest", [("base", 0.3, 0.3), ("step_up", 1.0, 1.0), ("step_to_rest", 0.0, 0.3),
                                                ("air_step_up", 0.5, 0.5)])
def test_a_forcing_case_is_judged_at_the_shields_number_it_ends_at(name, end, largest):
    case = {c.name: c for c in stress.CASES}[name]
    assert stress._shields_span(case.scene()) == (pytest.approx(end), pytest.approx(largest))


def test_the_forcing_cases_change_before_the_runs_average():
    for c in stress.CASES:
        if c.axis == "forcing" and c.values.get("forcing"):  # (and their steady twins)
            kind, table = __import__("sedtrans.forcing").forcing.parse(c.scene().forcing, c.scene().shields)
            assert kind == "table" and max(table[0::2]) <= stress.FORCING_BY < stress.control(c.scene()).min_transient


def test_a_periodic_forcing_has_no_end_value_for_the_map():
    with pytest.raises(ValueError, match="only a step, ramp or table"):
        stress._shields_span(Scene.from_dict({**stress.BASE, "forcing": "periodic 10 0.5"}))
