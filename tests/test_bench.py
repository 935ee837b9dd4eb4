"""tools/bench.py: the same deck timed on several engines in one invocation, paired continuations,
the cache key of the bench runs, and the results written as committed data."""
from __future__ import annotations

import json
import os

import pytest

import bench
import peer
from bench import engines
from sedtrans.engine import LiggghtsError

from conftest import TINY


def test_engines_times_the_same_deck_on_each_engine_with_the_fix_timing_itself(liggghts, cache):
    r = engines({"a": liggghts, "b": liggghts}, TINY, steps=300, repeats=2, cache=cache)
    assert set(r["runs"]) == {"a", "b"} and all(len(v) == 2 for v in r["runs"].values())
    for name, runs in r["runs"].items():
        for t in runs:
            assert t["steps"] == 300 and t["atoms"] > r["grains"]  # the base grains too
            # the fix's own time is part of the run's, never zero (it samples and solves)
            assert 0.0 < t["fix_own"] < t["loop"]
            assert 0.0 < t["fix_own_share"] < 1.0
            # its parts add up to it (each printed to 6 digits); 300 steps hold solves, and
            # no samples in a pass of their own: with the default hold (15 steps here) the
            # evaluations take every sample
            parts = t["fix_parts"]
            assert sum(parts.values()) == pytest.approx(t["fix_own"], rel=1e-4)
            assert parts["forces"] > 0.0 and parts["solves"] > 0.0
            assert TINY.resolved.hold_every > 1 and parts["samples"] == 0.0
            assert parts["files"] >= 0.0
        assert r["best"][name]["loop"] == min(t["loop"] for t in runs)
        assert r["best"][name]["fix_own"] == min(t["fix_own"] for t in runs)
    table = bench._engines_table(r)
    assert [row[0] for row in table["rows"]] == ["a", "b"] and table["rows"][0][-1] == 1.0
    assert all(len(row) == len(table["columns"]) for row in table["rows"])


def test_engines_refuses_what_is_not_an_engine(tmp_path, cache):
    missing = tmp_path / "no-such-liggghts"
    with pytest.raises(ValueError, match="no-such-liggghts is not an executable file"):
        engines({"old": missing}, TINY, steps=10, cache=cache)
    with pytest.raises(SystemExit):
        bench.main(["engines", "old"])  # not NAME=PATH


def test_engines_runs_the_engine_it_is_given_and_leaves_the_environment_alone(cache):
    """An executable that is no LIGGGHTS fails the run: the path given is the one run,
    passed to the engine explicitly (the environment is not touched)."""
    before = os.environ.get("SEDTRANS_LIGGGHTS")
    with pytest.raises(LiggghtsError, match="/bin/false"):
        engines({"false": "/bin/false"}, TINY, steps=10, cache=cache)
    assert os.environ.get("SEDTRANS_LIGGGHTS") == before


def test_bench_runs_are_cached_by_the_code_as_well_as_the_scene(tmp_path, monkeypatch):
    # a cached reference or knob run of another engine must not be reused: its numbers and
    # its wall time are that engine's
    from sedtrans.scene import RunControl, Scene
    scene, control = Scene(density_ratio=2.0, shields=0.3, length=50.0), RunControl()
    a, b = tmp_path / "a", tmp_path / "b"
    a.write_bytes(b"engine one")
    b.write_bytes(b"engine two")
    monkeypatch.setenv("SEDTRANS_LIGGGHTS", str(a))
    key_a = bench.case_key(scene, control)
    assert bench.case_key(scene, control) == key_a  # deterministic
    assert bench.case_key(scene, RunControl(max_time=900.0)) != key_a
    monkeypatch.setenv("SEDTRANS_LIGGGHTS", str(b))
    assert bench.case_key(scene, control) != key_a
    b.write_bytes(b"engine one")  # the same content again: the same key
    assert bench.case_key(scene, control) == key_a
    # a bed made by another layout is another bed: another key
    import sedtrans.bed
    monkeypatch.setattr(sedtrans.bed, "LAYOUT_VERSION", sedtrans.bed.LAYOUT_VERSION + 1)
    assert bench.case_key(scene, control) != key_a


def test_paired_continuations_resolve_what_independent_runs_cannot(tiny_result, cache):
    """bench paired: from the last state of a finished run, the reference (its own scene),
    the null (the averaging weight perturbed by 1e-9) and each variant, continued for the same steps.
    A variant with the reference's numerics under another name gives exactly 0 (the same
    deck, bit for bit); the null differs by round-off grown by chaos, far less than a real
    scheme change (every step against the default hold of 15 steps)."""
    from bench import paired
    r = paired([tiny_result.parent], {"same": {"fluid_hold": None}, "held": {"fluid_hold": 1}},
               steps=800, cache=cache)
    v = r["variants"]
    assert set(v) == {"null", "same", "held"} and all(x["n"] == 1 for x in v.values())
    assert v["same"]["mean"] == 0.0
    assert v["null"]["overrides"] == bench.PAIRED_NULL
    assert abs(v["null"]["mean"]) < 0.05 and abs(v["held"]["mean"]) > 0.0
    state = r["states"][0]
    assert state["step"] > 0 and state["flux"]["reference"] > 0.0
    table = bench._paired_table(r)
    by_name = {row[0]: row for row in table["rows"]}
    assert by_name["same"][2] == 0.0 and by_name["held"][1] == '{"fluid_hold": 1}'
    assert by_name["null"][2] == pytest.approx(100 * v["null"]["mean"])


def test_paired_refuses_bad_input_by_name(tiny_result, cache):
    from bench import paired
    with pytest.raises(ValueError, match="steps = 1 must be >= 2"):
        paired([tiny_result.parent], {}, steps=1, cache=cache)
    with pytest.raises(ValueError, match="'reference' names the run's own scene"):
        paired([tiny_result.parent], {"reference": {}}, steps=10, cache=cache)
    with pytest.raises(ValueError, match="variant typo: .*no_such_knob"):
        paired([tiny_result.parent], {"typo": {"no_such_knob": 3}}, steps=800, cache=cache)
    with pytest.raises(ValueError, match="fluid_hold = 0 is out of range"):
        paired([tiny_result.parent], {"zero": {"fluid_hold": 0}}, steps=800, cache=cache)
    with pytest.raises(ValueError, match="steps = 100 holds fewer than 3 records"):
        paired([tiny_result.parent], {}, steps=100, cache=cache)
    with pytest.raises(SystemExit):
        bench.main(["paired", str(tiny_result.parent), "--variant", "hold10"])  # no JSON


def test_knob_cases_set_each_knob_where_it_lives():
    """bench knobs: a numerical knob (a field of Numerics) or a physical one (bed_depth) changes
    the scene, any other the run control, each alone from the defaults; the reference runs the
    landed numerics; a knob of neither (a retired one) is refused by name."""
    from dataclasses import fields

    from sedtrans.numerics import Numerics
    from sedtrans.scene import RunControl, Scene
    cases = bench.knob_cases("bedload", "quick")
    label, knob, _, ref_scene, ref_control = cases[0]
    assert (label, knob) == ("reference", None) and ref_scene.numerics == Numerics(**bench.LANDED)
    assert ref_control.target_error is None and ref_control.max_time == bench.REFERENCE_TIME["quick"][1]
    assert [c[0] for c in cases[1:]] == [f"{k}={v}" for k, values in bench.KNOBS.items() for v in values]
    default = Scene(**bench.REFERENCES["bedload"]["scene"], **bench.REFERENCES["bedload"]["quick"])
    default_control = RunControl(target_error=bench.CASE_ERROR["quick"], max_time=1500.0)
    numerical = {f.name for f in fields(Numerics)}
    for label, knob, value, scene, control in cases[1:]:
        if knob in numerical:
            assert getattr(scene.numerics, knob) == value and control == default_control, label
            if knob == "fluid_update":  # its samples a tenth of it
                assert scene.numerics.fluid_sample == max(1, value // 10)
        elif knob == "bed_depth":
            assert scene == default.replace(bed_depth=value) and control == default_control
        else:
            assert scene == default and getattr(control, knob) == value, label
    with pytest.raises(ValueError, match="knob 'fluid_follow' is neither a scene value nor a RunControl field"):
        bench.knob_cases("bedload", "quick", knobs={"fluid_follow": [1e-3]})


#: A made-up two-column result: a label, a time in ms, and a value that was not measured.
FAKE = {"name": "fake", "title": "a made-up table", "columns": [("case", "", "what ran"), ("wall", "ms", "wall time")],
        "rows": [["a", 1.5], ["b", float("nan")]], "notes": "two rows"}


def test_a_result_is_written_with_its_provenance_in_strict_json(tmp_path):
    path = bench.write_result(**FAKE, command="tools/bench.py fake", commit="0123abc", directory=tmp_path,
                              date="2000-01-02", machine_info={"cpu": "some cpu", "cores": 2})
    assert path == tmp_path / "fake.json"

    def no_constants(name):  # NaN, Infinity: not JSON
        raise AssertionError(f"{name} in the file")

    r = json.loads(path.read_text(encoding="utf-8"), parse_constant=no_constants)
    assert list(r) == ["name", "title", "command", "commit", "date", "machine", "columns", "rows", "notes"]
    assert r["name"] == "fake" and r["title"] == "a made-up table" and r["notes"] == "two rows"
    assert r["command"] == "tools/bench.py fake" and r["commit"] == "0123abc" and r["date"] == "2000-01-02"
    assert r["machine"] == {"cpu": "some cpu", "cores": 2}
    assert r["columns"] == [{"name": "case", "unit": "", "doc": "what ran"}, {"name": "wall", "unit": "ms", "doc": "wall time"}]
    assert r["rows"] == [["a", 1.5], ["b", None]]  # not measured: null
    assert '"rows": [\n  ["a", 1.5],\n  ["b", null]\n ]' in path.read_text()  # a row a line: readable diffs
    assert not list(tmp_path.glob("*.tmp"))


def test_a_result_takes_today_and_this_machine_by_default(tmp_path):
    import datetime
    r = json.loads(bench.write_result(**FAKE, command="c", commit="x", directory=tmp_path).read_text())
    assert r["date"] == datetime.date.today().isoformat()
    assert r["machine"]["cores"] == os.cpu_count() and r["machine"]["cpu"]


@pytest.mark.parametrize("change,message", [
    ({"name": "../up"}, "result name '../up'"),
    ({"columns": [("case", "", "what ran"), ("wall", "ms")]}, r"column 1 is \('wall', 'ms'\)"),
    ({"columns": [("case", "", "a"), ("case", "", "b")]}, "column 'case' is named twice"),
    ({"rows": [["a", 1.5], ["b"]]}, "row 1 has 1 values for 2 columns"),
    ({"rows": [["a", {"x": 1}]]}, r"row 0, column wall: \{'x': 1\} is not"),
])
def test_a_bad_result_is_refused_by_name(tmp_path, change, message):
    with pytest.raises(ValueError, match=message):
        bench.write_result(**{**FAKE, **change}, command="c", commit="x", directory=tmp_path)
    assert not list(tmp_path.iterdir())


def test_the_cost_table_from_a_real_measurement(cache, tmp_path):
    """bench cost on the tiny bed, a few steps: the bare DEM adds nothing to itself, the fix
    times itself inside its runs, and the table holds what the record says."""
    r = bench.cost(TINY, steps=60, repeats=1, cache=cache)
    table = bench._cost_table(r)
    rows = {row[0]: row for row in table["rows"]}
    assert set(rows) == {"bare", "no_records", "full"}
    assert rows["bare"][2] == 0.0 and rows["bare"][3] is None  # no fix, no own time
    for v in ("no_records", "full"):
        assert rows[v][1] == pytest.approx(r["per_step"][v] * 1e3)
        assert 0.0 < rows[v][3] < 100.0
    assert f"{r['grains']} mobile grains" in table["notes"]
    path = bench.write_result("cost", **table, command="c", commit="x", directory=tmp_path)
    assert json.loads(path.read_text())["rows"][0][0] == "bare"


def test_the_knobs_scaling_and_peer_tables_from_made_up_records():
    row = {"label": "reference", "knob": None, "value": None, "seconds": 10.0, "bed_seconds": 0.0, "q_sat": 0.5,
           "q_sat_err": 0.01, "dq": 0.0, "dq_err": 0.01, "du": 0.0, "du_err": 0.001, "dphi": 0.0, "dphi_err": 0.002,
           "total_error": 0.02, "sqrt_d_over_g": 500.0}
    knobs = bench._knobs_table({"bedload": [row, {**row, "label": "fluid_hold=1", "seconds": 20.0}]}, "quick", None)
    assert [r[:3] for r in knobs["rows"]] == [["bedload", "reference", 10.0], ["bedload", "fluid_hold=1", 20.0]]
    assert "bedload 200 d" in knobs["notes"]
    scaling = bench._scaling_table({"steps": 100, "rows": [{"length": 50.0, "grains": 400, "nprocs": 2, "fix": True,
                                                            "per_step": 2e-3, "grain_steps_per_s": 2e5}]})
    assert scaling["rows"] == [[50.0, 400, 2, True, 2.0, 2e5]]
    ours = peer.per_grain(1e-3, 1000, 1.0, 15.0, 1.0, 1.0)
    yade = {**peer.per_grain(4e-3, 1000, 1.0, 6.5, 1.0, 1.0), "code": "Yade x", "grains": 1000, "cpu_share": 0.99,
            "load_before": 1.0, "load_after": 1.1, "command": "yade -x driver.py"}
    table = bench._peer_table({"ours": ours, "yade": yade, "ours_grains": 1000, "speedup": peer.speedup(ours, yade)})
    assert [r[0] for r in table["rows"]] == ["sedtrans", "Yade x"]
    assert table["rows"][0][4] == pytest.approx(15.0)  # ms per t_c: 1 ms per step, 15 steps per t_c
    for t in (knobs, scaling, table):
        assert t["rows"] and all(len(r) == len(t["columns"]) for r in t["rows"])


def test_the_tool_runs_as_a_script_and_refuses_a_bad_result_name(repo):
    import subprocess
    import sys
    res = subprocess.run([sys.executable, "tools/bench.py", "cost", "--name", "../up"], cwd=repo,
                         capture_output=True, text=True)
    assert res.returncode == 2 and "--name '../up': use letters" in res.stderr


def test_a_subcommand_writes_its_record_and_its_table_with_the_command_and_commit(tiny_result, cache, tmp_path,
                                                                                  monkeypatch):
    """bench paired from the command line: the whole record in bench/out, the table in
    bench/results, naming the command and the commit measured (here in a scratch BENCH_DIR)."""
    from sedtrans.results import git_commit
    monkeypatch.setattr(bench, "BENCH_DIR", tmp_path)
    monkeypatch.setattr(bench, "RESULTS_DIR", tmp_path / "results")
    monkeypatch.setenv("SEDTRANS_CACHE", str(cache))
    argv = ["paired", str(tiny_result.parent), "--variant", 'held={"fluid_hold": 1}', "--steps", "800", "--name", "p1"]
    assert bench.main(argv) == 0
    record = json.loads((tmp_path / "out" / "p1.json").read_text())
    table = json.loads((tmp_path / "results" / "p1.json").read_text())
    assert table["command"] == "tools/bench.py " + " ".join(argv[:3]) + " 'held={\"fluid_hold\": 1}' --steps 800 --name p1"
    assert table["commit"] == git_commit() and len(table["commit"]) == 40
    assert [row[0] for row in table["rows"]] == ["null", "held"]
    assert table["rows"][1][2] == pytest.approx(100 * record["variants"]["held"]["mean"])
