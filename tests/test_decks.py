"""Deck templates: every template renders, stands alone, and runs by hand."""
from __future__ import annotations

import subprocess

import numpy as np
import pytest

from sedtrans import decks, engine, rawio

TEMPLATES = ["bed_prepare.in", "transport.in", "settling.in", "smooth_wall.in", "static_bed.in", "collision.in"]


@pytest.mark.parametrize("template", TEMPLATES)
def test_template_has_parameters_and_renders_standalone(template):
    params = decks.template_parameters(template)
    assert params, f"{template} declares no parameters"
    text = decks.render(template, {}, header="scene: test")
    assert text.startswith("# scene: test")
    # includes of inputs/ are inlined, so the deck runs anywhere
    assert "include         contacts.in" not in text


def test_rendered_values_land_in_the_parameter_block():
    text = decks.render("settling.in", {"nu": 0.25, "steps": 7})
    assert "variable        nu          index 0.25" in text
    assert "variable        steps       index 7" in text


def test_unknown_parameter_is_named():
    with pytest.raises(decks.DeckError, match="has no parameter 'viscosity'"):
        decks.render("settling.in", {"viscosity": 1.0})


def test_value_with_white_space_is_refused():
    with pytest.raises(decks.DeckError, match="white space"):
        decks.render("settling.in", {"velocity_file": "a b.txt"})


def test_rendered_deck_runs_by_hand_and_takes_var_overrides(tmp_path, liggghts):
    decks.write_deck(tmp_path / "deck.in", "settling.in", {"steps": 200, "every": 50})
    res = subprocess.run([str(liggghts), "-in", "deck.in", "-var", "velocity_file", "mine.txt"], cwd=tmp_path,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stdout[-2000:]
    steps, rec = rawio.read_ave_time(tmp_path / "mine.txt")
    assert list(steps) == [0, 50, 100, 150, 200]
    assert (rec[1:, 1] < 0).all()     # falling from rest


def test_smoke_deck_is_a_plain_deck(deck_dir):
    engine.run_deck("inputs/smoke_bed.in", deck_dir, variables={"steps": 100})


def test_contact_constants_live_in_contacts_in_only():
    """One place for each contact constant: inputs/contacts.in; Scene reads its defaults
    there, the other templates include it, and a rendered deck carries the scene's value."""
    from sedtrans.deckvalues import contact_values
    from sedtrans.scene import CONTACT_DEFAULTS, Scene
    names = set(CONTACT_DEFAULTS)
    assert names == {"kn", "kt_ratio", "gn", "gt_ratio", "mu"}
    for path in decks.inputs_dir().glob("*.in"):
        if path.name == "contacts.in":
            continue
        own = decks._split(path.read_text(), path.name)[1] if "# --- parameters ---" in path.read_text() else []
        assert not [ln for ln in own if any(f" {n} " in ln for n in names)], path.name
    scene = Scene(density_ratio=2.0, shields=0.3, stiffness=2e4)
    assert scene.friction == CONTACT_DEFAULTS["mu"] == 0.5
    text = decks.render("transport.in", contact_values(scene))
    assert "variable        kn          index 20000.0" in text


def test_the_transport_deck_declares_its_extension_points_empty_by_default():
    params = decks.template_parameters("transport.in")
    assert params["extra_records"] == "/dev/null" and params["extra_fix_keywords"] == '""'
    assert set(decks.EXTENSION_POINTS.values()) <= set(params)
    text = decks.render("transport.in", {}, records="more.in", fix_keywords=["dz", 1.5, "dzmax", 1.5])
    assert "variable        extra_records index more.in" in text
    assert 'variable        extra_fix_keywords index "dz 1.5 dzmax 1.5"' in text


@pytest.mark.parametrize("template,kw,message", [
    ("settling.in", {"records": "more.in"}, "settling.in declares no extension point extra_records"),
    ("settling.in", {"fix_keywords": ["dz", 1]}, "settling.in declares no extension point extra_fix_keywords"),
    ("transport.in", {"fix_keywords": ["dz", "1 &"]}, "fix keyword '1 &' is empty or holds white space"),
    ("transport.in", {"fix_keywords": ["#", "x"]}, "fix keyword '#'"),
    ("transport.in", {"fix_keywords": [""]}, "fix keyword '' is empty"),
])
def test_a_bad_extension_is_refused_by_name(template, kw, message):
    with pytest.raises(decks.DeckError, match=message):
        decks.render(template, {}, **kw)
    with pytest.raises(decks.DeckError, match="extra_records is given twice"):
        decks.render("transport.in", {"extra_records": "a.in"}, records="b.in")


def _transport(directory, bed, nprocs=1, **extensions):
    from sedtrans.deckvalues import transport_values
    from sedtrans.run import intervals

    from conftest import QUICK, TINY
    directory.mkdir()
    values = transport_values(TINY, bed, intervals(TINY, QUICK), bed.restart, 4 * TINY.resolved.update_every)
    decks.write_deck(directory / "transport.in", "transport.in", values, **extensions)
    engine.run_deck("transport.in", directory, nprocs=nprocs)
    return directory


def test_the_extension_points_add_to_a_run_and_leave_its_records_alone(tmp_path, cache):
    """Extra records (a file of commands included before run) leave the run's own records
    bit for bit as they are without them; extra fix keywords reach the fix (here the grid
    spacing dz of 1 d, on 2 ranks: the include is read by the first rank)."""
    from sedtrans.bed import prepare_bed

    from conftest import TINY
    bed = prepare_bed(TINY, cache=cache)
    (tmp_path / "more.in").write_text("compute more_ke all ke\n"
                                      "fix more all ave/time ${fluid_update} 1 ${fluid_update} c_more_ke file more.txt\n")
    plain = _transport(tmp_path / "plain", bed)
    more = _transport(tmp_path / "more", bed, records=tmp_path / "more.in")
    for name in ("seg_timeseries.txt", "seg_budget.txt", "seg_fluid.txt", "seg_grains.txt", "segment.restart"):
        assert (plain / name).read_bytes() == (more / name).read_bytes(), name
    steps, ke = rawio.read_ave_time(more / "more.txt")
    assert list(steps) == [TINY.resolved.update_every * k for k in range(5)] and (ke[1:] > 0).all()  # from the bed's step 0
    assert not (plain / "more.txt").exists()
    grid = _transport(tmp_path / "grid", bed, nprocs=2, records=tmp_path / "more.in", fix_keywords=["dz", 1.0, "dzmax", 1.0])
    _, _, fluid = rawio.read_fluid_profiles(grid / "seg_fluid.txt")
    _, _, default = rawio.read_fluid_profiles(plain / "seg_fluid.txt")
    spacing = np.diff(fluid["z"][-1])
    assert spacing[:-1] == pytest.approx(1.0, abs=1e-9) and 0.0 < spacing[-1] <= 1.0  # the last cell ends at zhi
    assert np.diff(default["z"][-1]).min() < 0.1  # the default grid: 0.2 nu/u_* at the bed
    assert (grid / "more.txt").exists()


def _command(text: str, start: str) -> str:
    """The LIGGGHTS command starting with ``start``, its continuation lines (``&``) joined."""
    lines = text.splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith(start))
    words = []
    while True:
        words.append(lines[i].rstrip().rstrip("&"))
        if not lines[i].rstrip().endswith("&"):
            return " ".join(" ".join(words).split())
        i += 1


@pytest.mark.parametrize("values,update,sample,hold", [({}, 90, 30, 15), ({"fluid_hold": 1}, 90, 10, 1),
                                                      ({"density_ratio": 2000.0, "shields": 0.1}, 90, 30, 15)])
def test_the_transport_deck_takes_the_resolved_numerics_and_no_retired_keyword(values, update, sample, hold):
    """What fix rans/column gets: the scene's solve, sample and hold intervals (the samples
    offset is the fix's own affair), and none of the retired keywords."""
    from types import SimpleNamespace
    from sedtrans import records
    from sedtrans.deckvalues import transport_values
    from sedtrans.scene import Scene
    scene = Scene.from_dict({"density_ratio": 2.0, "shields": 0.3, **values})
    bed = SimpleNamespace(surface=10.0, info={"base_top": 1.2})
    iv = records.Intervals(dt=1e-3, timeseries=update, profile=5 * update, snapshot=25 * update, segment=250 * update)
    vals = transport_values(scene, bed, iv, "bed.restart", 900)
    assert (vals["fluid_update"], vals["fluid_sample"], vals["fluid_hold"]) == (update, sample, hold)
    assert vals["skin"] == scene.resolved.skin and vals["dt"] == 1e-3
    fix = _command(decks.render("transport.in", vals), "fix             fluid grains rans/column")
    assert "update ${fluid_update} sample ${fluid_sample} window ${fluid_window} dzfraction ${dz_fraction} " \
           "hold ${fluid_hold} inertia ${fluid_inertia} ${fluid_schedule} fluctuations ${fluid_fluctuations} " \
           "${fluid_lid} moving mobile" in fix
    assert vals["fluid_inertia"] == "off" and vals["fluid_schedule"] == []  # the steady column: adds nothing
    assert "fluctuations ${fluid_fluctuations}" in fix and vals["fluid_fluctuations"] == ["off"]
    on = transport_values(scene.replace(fluctuations=True, fluctuation_seed=12), bed, iv, "bed.restart", 900)
    # planar (the default geometry): no spanwise fluctuation, which would push the grains out of their plane
    assert on["fluid_fluctuations"] == ["on", "12", "sigma_y", "0"]
    periodic = scene.replace(geometry="periodic", width=2.4, fluctuations=True, fluctuation_seed=12)
    assert transport_values(periodic, bed, iv, "bed.restart", 900)["fluid_fluctuations"] == ["on", "12"]
    # the lid: at the column top (the top of the box), when asked for or with the fluctuations
    assert vals["fluid_lid"] == [] and transport_values(scene.replace(lid=True), bed, iv, "bed.restart", 900)[
        "fluid_lid"] == ["lid", vals["zhi"]] == ["lid", scene.box_height] == on["fluid_lid"]
    assert transport_values(scene.replace(fluctuations=True, lid=False), bed, iv, "bed.restart", 900)["fluid_lid"] == []
    assert not {"forces", "follow", "holdlinear", "offset"} & set(fix.split())
    assert not {"fluid_forces", "fluid_follow", "fluid_hold_linear", "fluid_sample_offset"} & \
        set(decks.template_parameters("transport.in"))
