"""The identity of a scene's run and of its bed: one versioned hash of the resolved values."""
from __future__ import annotations

import json
from types import SimpleNamespace

import pytest

from sedtrans import identity, records, sweep
from sedtrans.deckvalues import transport_values
from sedtrans.run import RunError, run_scene
from sedtrans.scene import Scene
from sedtrans.segments import RunStore, StoreError

from conftest import QUICK, TINY

DEFAULT = Scene(density_ratio=2.0, shields=0.3)
BED = SimpleNamespace(surface=10.0, info={"base_top": 1.2})
IV = records.Intervals(dt=1e-3, timeseries=90, profile=450, snapshot=2250, segment=22500)


def _deck(scene: Scene) -> dict:
    return transport_values(scene, BED, IV, "bed.restart", 900)


@pytest.mark.parametrize("written", [
    {"fluid_hold": 15, "fluid_sample": 30, "fluid_update": 90},   # what the default hold resolves to
    {"grid_fraction": 0.2, "fluid_window": 1.0, "neighbor_skin": 0.3},  # the fix's and the regime's defaults
    {"height": DEFAULT.box_height},
    {"bed_grains": DEFAULT.n_grains},
], ids=["hold", "fix-defaults", "height", "grains"])
def test_scenes_written_apart_that_run_alike_have_one_key(written):
    """The key is a hash of the resolved values: a scene that spells out what another leaves
    to be chosen renders the same deck and has the same key (and bed key)."""
    spelled = DEFAULT.replace(**written)
    assert spelled != DEFAULT
    assert _deck(spelled) == _deck(DEFAULT)
    assert spelled.key() == DEFAULT.key() and spelled.bed_key() == DEFAULT.bed_key()


@pytest.mark.parametrize("changed", [
    {"shields": 0.31}, {"reynolds": 11.0}, {"density_ratio": 2.5}, {"friction": 0.4}, {"seed": 2},
    {"geometry": "periodic", "width": 2.4}, {"length": 999.0}, {"bed_depth": 9.0}, {"height": 60.0},
    {"steps_per_contact": 16.0}, {"column_depth": 4.0}, {"grid_fraction": 0.1}, {"fluid_update": 180},
    {"fluid_sample": 15}, {"fluid_hold": 1}, {"fluid_window": 2.0}, {"neighbor_skin": 0.4},
    {"frozen_depth": 3.0}, {"bed_unit": 100.0},
])
def test_every_value_a_run_uses_is_in_its_key(changed):
    assert DEFAULT.replace(**changed).key() != DEFAULT.key()


#: run keys of schema 2 made before the fluctuations were a field (computed by the code of main
#: at 41c7387): a field added since must leave them as they were while it is off
@pytest.mark.parametrize("values,key", [
    ({"density_ratio": 2.0, "shields": 0.3, "length": 120.0, "bed_depth": 8.0}, "4b6a7cf7c5eb30f7"),
    ({"density_ratio": 2000.0, "shields": 0.1, "length": 200.0}, "0fd7c7cfde624b5b"),
])
def test_keys_made_before_the_fluctuations_are_unchanged_while_they_are_off(values, key):
    scene = Scene.from_dict(values)
    assert scene.key() == key
    assert scene.replace(fluctuations=False, fluctuation_seed=9).key() == key  # the seed does not act when off
    on = scene.replace(fluctuations=True)
    assert on.key() != key and on.replace(fluctuation_seed=2).key() != on.key()
    assert scene.replace(lid=False).key() == key and scene.replace(lid=True).key() != key
    # the fluctuations bring the lid (lid None): the same run as asking for both
    assert on.has_lid and on.key() == on.replace(lid=True).key() != on.replace(lid=False).key()


def test_the_key_carries_the_schema_version_and_the_bed_key_does_not(monkeypatch):
    """A new schema version renames every run, and leaves the bed cache as it is."""
    key, bed = DEFAULT.key(), DEFAULT.bed_key()
    assert identity.SCHEMA_VERSION == 2
    monkeypatch.setattr(identity, "SCHEMA_VERSION", 3)
    assert DEFAULT.key() != key and DEFAULT.bed_key() == bed
    assert identity.record(DEFAULT)["schema"] == 3


@pytest.mark.parametrize("values,bed_key", [
    ({"density_ratio": 2.0, "shields": 0.3, "length": 120.0, "bed_depth": 8.0}, "94e45c5c6786277b"),   # the demo
    ({"density_ratio": 2.0, "shields": 0.3}, "5263899df2c435be"),                                      # paper size
    ({"density_ratio": 2000.0, "shields": 0.1, "length": 200.0}, "209c8f5cfc4ea4f6"),
    ({"density_ratio": 2.0, "shields": 0.3, "steps_per_contact": 50.0, "bed_unit": 100.0}, "b4ea0464f6ea2e68"),
    ({"density_ratio": 2.0, "shields": 0.3, "geometry": "periodic", "width": 2.4, "length": 40.0, "bed_grains": 300},
     "cba3bec06b83576e"),
])
def test_bed_keys_are_those_the_bed_cache_already_holds(values, bed_key):
    """The bed's identity did not move with the scene's schema: these are the keys of the
    same scenes before it (so cached beds are found again)."""
    assert Scene.from_dict(values).bed_key() == bed_key


def test_a_run_directory_of_an_older_schema_is_refused_by_name(tmp_path):
    """A run directory whose scene.json has no schema (made before the identity had a version)
    is not resumed: the run stops before anything runs, saying which schema made it."""
    out = tmp_path / "old"
    out.mkdir()
    stored = json.dumps({"scene": TINY.to_dict(), "control": QUICK.to_dict()})
    (out / "scene.json").write_text(stored)
    words = (r"holds a run made under scene-identity schema 1, and this sedtrans uses schema 2 \(the held-fluid "
             r"knobs were retired.*\): it is not resumed \(use another --out, or delete the directory")
    with pytest.raises(StoreError, match=words):
        run_scene(TINY, QUICK, out, progress=False)
    assert (out / "scene.json").read_text() == stored and not (out / "segments").exists()
    with RunStore(out) as store, pytest.raises(StoreError, match=words):
        store.claim(identity.record(TINY))


def test_a_run_directory_of_the_same_schema_is_told_apart_by_its_key(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "scene.json").write_text(json.dumps(identity.record(TINY.replace(shields=0.4))))
    with RunStore(out) as store:
        with pytest.raises(StoreError, match="holds a run of another scene"):
            store.claim(identity.record(TINY))
        store.claim(identity.record(TINY.replace(shields=0.4, numerics=TINY.numerics)))  # the same run: taken


def test_a_run_cannot_start_from_a_run_of_an_older_schema(tmp_path):
    src = tmp_path / "old"
    src.mkdir()
    (src / "scene.json").write_text(json.dumps({"scene": TINY.to_dict()}))
    with pytest.raises(RunError, match=r"start_from .*old: holds a run made under scene-identity schema 1.*start "
                                       r"from a run made by this version"):
        run_scene(TINY, QUICK, tmp_path / "new", progress=False, start_from=src)


def test_a_sweep_says_which_directories_of_an_older_schema_it_does_not_resume(tmp_path, capsys):
    spec = sweep.load_spec(grid={"shields": [0.2, 0.3]}, fixed={"density_ratio": 2.0, "length": 12.0},
                           control=QUICK.to_dict())
    runs = sweep.entries(spec)
    old = tmp_path / "scenes" / "s2_shields0.3_Re10-5652771a"
    old.mkdir(parents=True)
    (old / "scene.json").write_text(json.dumps({"scene": runs[1].scene.to_dict()}))
    current = runs[0].directory(tmp_path)
    current.mkdir(parents=True)
    (current / "scene.json").write_text(json.dumps(identity.record(runs[0].scene)))
    assert sweep.report_older_runs(tmp_path, runs) == [old]
    err = capsys.readouterr().err
    assert err.startswith(f"sweep: 1 scene directory in {tmp_path / 'scenes'} (e.g. {old.name}) was made under an "
                          "older scene-identity schema (this sedtrans uses 2) and is not resumed")
