"""sedtrans.bench engines: the same deck timed on several engines in one invocation."""
from __future__ import annotations

import os

import pytest

from sedtrans import bench
from sedtrans.bench import engines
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
            # samples in a pass of their own beside them unless the evaluations take every
            # sample (the default hold's offset)
            parts = t["fix_parts"]
            assert sum(parts.values()) == pytest.approx(t["fix_own"], rel=1e-4)
            assert parts["forces"] > 0.0 and parts["solves"] > 0.0
            assert parts["samples"] == 0.0 if TINY.sample_offset else parts["samples"] > 0.0
            assert parts["files"] >= 0.0
        assert r["best"][name]["loop"] == min(t["loop"] for t in runs)
        assert r["best"][name]["fix_own"] == min(t["fix_own"] for t in runs)


def test_engines_refuses_what_is_not_an_engine(tmp_path, cache):
    missing = tmp_path / "no-such-liggghts"
    with pytest.raises(ValueError, match="no-such-liggghts is not an executable file"):
        engines({"old": missing}, TINY, steps=10, cache=cache)
    with pytest.raises(SystemExit):
        bench.main(["engines", "old"])  # not NAME=PATH


def test_engines_runs_the_engine_it_is_given_and_restores_the_environment(cache):
    """An executable that is no LIGGGHTS fails the run: the path given is the one run."""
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
    from sedtrans.bench import paired
    r = paired([tiny_result.parent], {"same": {"fluid_hold": None}, "held": {"fluid_hold": 1}},
               steps=800, cache=cache)
    v = r["variants"]
    assert set(v) == {"null", "same", "held"} and all(x["n"] == 1 for x in v.values())
    assert v["same"]["mean"] == 0.0
    assert v["null"]["overrides"] == bench.PAIRED_NULL
    assert abs(v["null"]["mean"]) < 0.05 and abs(v["held"]["mean"]) > 0.0
    state = r["states"][0]
    assert state["step"] > 0 and state["flux"]["reference"] > 0.0


def test_paired_refuses_bad_input_by_name(tiny_result, cache):
    from sedtrans.bench import paired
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
