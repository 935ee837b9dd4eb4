"""Sweeps: concurrency, one failing scene not stopping the others, resuming."""
from __future__ import annotations

import csv
import json

import h5py
import numpy as np
import pytest

from sedtrans import engine
from sedtrans.scene import SceneError
from sedtrans.sweep import chains, expand, load_spec, run_sweep, scene_dir

FIXED = {"density_ratio": 2.0, "length": 12.0, "bed_depth": 6.0, "column_depth": 4.0, "seed": 4}  # conftest.TINY
COMPLETED = {"steady", "not_steady"}
CONTROL = {"max_time": 14.0, "average_time": 6.0, "min_transient": 2.0, "segment_time": 4.0, "block_time": 0.5,
           "snapshot_interval": 1.0, "profile_interval": 0.5, "min_average_time": 0.0}


@pytest.fixture
def failing_engine(tmp_path, monkeypatch):
    """An engine that fails in the shields = 0.3 scene while the flag file exists."""
    flag = tmp_path / "fail.flag"
    flag.touch()
    wrapper = tmp_path / "liggghts-wrapper"
    wrapper.write_text(f"""#!/bin/sh
case "$PWD" in
  *shields0.3_*) if [ -e {flag} ]; then echo "ERROR: injected failure for the test"; exit 1; fi ;;
esac
exec {engine.liggghts_path()} "$@"
""")
    wrapper.chmod(0o755)
    monkeypatch.setenv("SEDTRANS_LIGGGHTS", str(wrapper))
    return flag


def test_sweep_survives_a_failing_scene_and_reruns_only_it(tmp_path, failing_engine):
    spec = load_spec(grid={"shields": [0.2, 0.3, 0.4]}, fixed=FIXED, control=CONTROL)
    out = tmp_path / "sweep"
    counts = run_sweep(spec, out, cores=2, progress=False, cache=tmp_path / "cache")
    assert counts == {"done": 2, "failed": 1, "skipped": 0}
    scenes = expand(spec)
    failed = json.loads((scene_dir(out, scenes[1]) / "failed.json").read_text())
    assert "injected failure" in failed["error"] and "injected failure" in failed["log_tail"]
    with h5py.File(out / "sweep.h5", "r") as f:
        status = [s.decode() if isinstance(s, bytes) else s for s in f["status"][()]]
        # a 12 d box may still drift after 14 sqrt(d/g): finished either way, not failed
        assert status[1] == "failed" and {status[0], status[2]} <= COMPLETED
        assert f["q_sat"][0] > 0 and f["q_sat"][2] > f["q_sat"][0]   # more flux at higher Shields
    with open(out / "sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["status"] for r in rows] == status

    finished = {i: (scene_dir(out, scenes[i]) / "result.h5").stat().st_mtime_ns for i in (0, 2)}
    failing_engine.unlink()
    counts = run_sweep(spec, out, cores=2, progress=False, cache=tmp_path / "cache")
    assert counts == {"done": 1, "failed": 0, "skipped": 2}
    for i, mtime in finished.items():
        assert (scene_dir(out, scenes[i]) / "result.h5").stat().st_mtime_ns == mtime
    assert not (scene_dir(out, scenes[1]) / "failed.json").exists()
    with h5py.File(out / "sweep.h5", "r") as f:
        assert {(s.decode() if isinstance(s, bytes) else s) for s in f["status"][()]} <= COMPLETED


def test_sweep_file_in_toml(tmp_path):
    toml = tmp_path / "sweep.toml"
    toml.write_text("""
[scene]
length = 40.0
[grid]
density_ratio = [2.0, 2000.0]
shields = [0.1, 0.2, 0.3]
[control]
max_time = 400.0
""")
    spec = load_spec(toml)
    scenes = expand(spec)
    assert len(scenes) == 6 and {s.length for s in scenes} == {40.0}
    assert spec.control.max_time == 400.0


def test_numerical_parameters_are_named_in_sweep_files_and_grids_as_before(tmp_path):
    """The numerics (their own class in Python) keep their flat names in a sweep file and a
    grid; a walk along one of them still needs one bed."""
    toml = tmp_path / "sweep.toml"
    toml.write_text("""
[scene]
density_ratio = 2.0
shields = 0.3
steps_per_contact = 25.0
frozen_depth = 3.0
[grid]
fluid_hold = [1, 5]
""")
    scenes = expand(load_spec(toml))
    assert [s.resolved.hold_every for s in scenes] == [1, 5]
    assert {(s.numerics.steps_per_contact, s.numerics.frozen_depth) for s in scenes} == {(25.0, 3.0)}
    assert len({s.bed_key() for s in scenes}) == 1 and len({s.key() for s in scenes}) == 2
    plan = chains(load_spec(toml, walk={"parameter": "fluid_hold", "direction": "up"}))
    assert [[e.scene.numerics.fluid_hold for e in chain] for chain in plan] == [[1, 5]]
    with pytest.raises(SceneError, match="walk parameter 'steps_per_contact' changes the bed"):
        chains(load_spec(toml, grid={"steps_per_contact": [25.0, 50.0]},
                         walk={"parameter": "steps_per_contact"}))


@pytest.mark.parametrize("kwargs,message", [
    ({"grid": {"shields": []}}, "non-empty list"),
    ({"grid": {"shields": [0.1, -0.2]}}, "shields = -0.2 is out of range"),
    ({"grid": {"shield": [0.1]}}, "unknown parameter shield"),
    ({"control": {"max_tme": 3.0}}, "unknown parameter max_tme"),
    ({"grid": {"fluid_follow": [1e-3]}}, "fluid_follow = 0.001: the parameter fluid_follow was retired"),
    ({"fixed": {**FIXED, "fluid_hold_order": 1}}, "the parameter fluid_hold_order was retired"),
])
def test_bad_sweep_is_refused_before_anything_runs(tmp_path, kwargs, message):
    with pytest.raises(SceneError, match=message):
        expand(load_spec(**{"fixed": FIXED, **kwargs}))


# ---------------------------------------------------------------------------
# walks: each scene of a chain starts from the previous one's final state

def test_a_walk_down_in_shields_chains_the_runs(tmp_path, failing_engine):
    """shields 0.3 then 0.2, walking down.  While the engine fails in the 0.3 scene, the 0.2
    scene is not run and is recorded as such; on the rerun the 0.3 scene runs from rest and
    the 0.2 scene from its final grains (the first record of the second run is the last of
    the first, exactly), and its result and the table say so."""
    from sedtrans.results import read_result
    from sedtrans.sweep import chains
    spec = load_spec(grid={"shields": [0.2, 0.3]}, fixed=FIXED, control=CONTROL, walk={"parameter": "shields"})
    out = tmp_path / "walk"
    first, second = chains(spec)[0]
    assert (first.scene.shields, second.scene.shields) == (0.3, 0.2)
    assert run_sweep(spec, out, cores=2, progress=False, cache=tmp_path / "cache") == \
        {"done": 0, "failed": 2, "skipped": 0}
    blocked = json.loads((second.directory(out) / "failed.json").read_text())
    assert blocked["type"] == "WalkInterrupted" and "has no result" in blocked["error"]

    failing_engine.unlink()
    assert run_sweep(spec, out, cores=2, progress=False, cache=tmp_path / "cache") == \
        {"done": 2, "failed": 0, "skipped": 0}
    a, b = read_result(first.directory(out) / "result.h5"), read_result(second.directory(out) / "result.h5")
    assert a.attrs["start_from"] == "bed at rest"
    assert b.attrs["start_from"] == str(first.directory(out).resolve())
    assert b.attrs["start_from_shields"] == 0.3
    assert b.timeseries["sum_u"][0] == pytest.approx(a.timeseries["sum_u"][-1], rel=1e-12)
    assert a.timeseries["sum_u"][-1] > 10 * abs(a.timeseries["sum_u"][0])     # the grains were moving
    assert first.directory(out).name.endswith("-down")
    with h5py.File(out / "sweep.h5", "r") as f:
        assert [x.decode() if isinstance(x, bytes) else x for x in f["branch"][()]] == ["down", "down"]
        assert f["walk_order"][()].tolist() == [0, 1]
        assert f["shields"][()].tolist() == [0.3, 0.2]
        assert f["start_from_shields"][1] == 0.3 and np.isnan(f["start_from_shields"][0])
    # finished walks are skipped as a whole
    assert run_sweep(spec, out, cores=2, progress=False, cache=tmp_path / "cache")["skipped"] == 2


def test_walk_in_both_directions_makes_two_chains_in_toml(tmp_path):
    toml = tmp_path / "walk.toml"
    toml.write_text("""
[scene]
density_ratio = 2.0
[grid]
shields = [0.1, 0.3, 0.2]
seed = [1, 2]
[walk]
parameter = "shields"
direction = "both"
""")
    from sedtrans.sweep import chains
    plan = chains(load_spec(toml))
    assert len(plan) == 4
    assert [e.scene.shields for e in plan[0]] == [0.3, 0.2, 0.1] and {e.branch for e in plan[0]} == {"down"}
    assert [e.scene.shields for e in plan[1]] == [0.1, 0.2, 0.3] and {e.branch for e in plan[1]} == {"up"}
    assert {e.scene.seed for e in plan[2]} == {2}
    dirs = {e.directory(tmp_path) for c in plan for e in c}
    assert len(dirs) == 12                     # the same scene down and up runs in two directories


@pytest.mark.parametrize("walk,message", [
    ({"parameter": "reynolds"}, "must be a grid entry with at least two values"),
    ({"parameter": "shields", "direction": "sideways"}, "direction must be one of down, up, both"),
    ({"parameter": "length"}, "changes the bed"),
    ({"parameter": "shields", "speed": 2}, "unknown key speed in"),
])
def test_bad_walk_is_refused_before_anything_runs(walk, message):
    from sedtrans.sweep import chains
    with pytest.raises(SceneError, match=message):
        chains(load_spec(grid={"shields": [0.1, 0.2], "length": [12.0, 16.0]}, fixed=FIXED, walk=walk))


def test_cli_refuses_a_walk_on_slurm(tmp_path):
    from sedtrans.cli import main
    assert main(["sweep", "--grid", "shields=0.1,0.2", "--param", "density_ratio=2", "--walk", "shields:down",
                 "--scheduler", "slurm", "--out", str(tmp_path / "x")]) == 2


def test_a_missing_engine_stops_the_sweep_before_any_run(tmp_path, monkeypatch):
    """A missing engine is said once, by its path, before any run: no scene directory records
    a failure (which a campaign would archive as a finished sweep of failed runs)."""
    missing = tmp_path / "no-such-liggghts"
    monkeypatch.setenv("SEDTRANS_LIGGGHTS", str(missing))
    spec = load_spec(grid={"shields": [0.2, 0.3]}, fixed=FIXED, control=CONTROL, walk={"parameter": "shields"})
    out = tmp_path / "sweep"
    with pytest.raises(engine.LiggghtsError, match=str(missing)):
        run_sweep(spec, out, cores=2, progress=False, cache=tmp_path / "cache")
    assert not list(out.rglob("failed.json")) and not (out / "sweep.h5").exists()
