"""Running a scene: end to end on a tiny scene, the documented result layout,
killed runs, MPI, and the command line's handling of bad input."""
from __future__ import annotations

import json
import math
import re
import os
import signal
import subprocess
import sys
import time
from dataclasses import fields
from pathlib import Path

import h5py
import numpy as np
import pytest

#: these run LIGGGHTS scenes (seconds each): slow, and still part of make test
pytestmark = pytest.mark.slow

from sedtrans.results import read_result
from sedtrans.run import run_scene
from sedtrans.scene import RunControl

from conftest import QUICK, TINY  # the tiny scene of the session fixtures cache and tiny_result


def test_tiny_scene_writes_the_documented_layout(tiny_result):
    with h5py.File(tiny_result, "r") as f:
        for name in TINY.to_dict():
            assert f"scene.{name}" in f.attrs
        for fld in fields(RunControl):
            assert f"control.{fld.name}" in f.attrs
        for key in ("sedtrans_version", "git_commit", "created", "status", "bed_key"):
            assert key in f.attrs
        assert (f.attrs["scene_key"], f.attrs["identity_schema"]) == (TINY.key(), 2)
        for key in ("q_sat", "q_sat_err", "n", "u_bar", "lambda", "z0"):
            assert f["summary"][key].shape == () and "units" in f["summary"][key].attrs
        for key in ("z", "phi", "flux_density", "u", "tau_f", "ell"):
            assert f["profiles"][key].shape == f["profiles"]["z"].shape
        assert f["timeseries"]["t"].shape == f["timeseries"]["q"].shape
        assert f["snapshots"]["vx"].shape == (len(f["snapshots"]["t"]), len(f["snapshots"]["id"]))


def test_tiny_scene_transports_and_balances_momentum(tiny_result):
    r = read_result(tiny_result)
    s = r.summary
    assert s["q_sat"] > 0 and 0 < s["q_sat_err"] < s["q_sat"]
    assert r.attrs["status"] == "steady"
    # Eqs. 32-33 give n u_bar = sum u / A exactly, so Eq. 29 / Eq. 31 is the u-weighted mean
    # grain volume over (pi/6) d^3: between the smallest and the largest grain's
    ts = r.timeseries
    w = ts["t"] >= s["t_steady"] - 1e-9
    area = TINY.length * TINY.width
    assert s["n"] * s["u_bar"] == pytest.approx(ts["sum_u"][w].mean() / area, rel=1e-9)
    ratio = s["q_sat"] * s["phi_bed"] * math.sqrt(TINY.density_ratio - 1) / (math.pi / 6 * s["n"] * s["u_bar"])
    assert TINY.min_diameter**3 < ratio < TINY.max_diameter**3
    p = r.profiles
    # Eq. 16 in Table I units: tau_f + tau_p = Shields, and tau_f -> Shields above the grains
    np.testing.assert_allclose(p["tau_f"] + p["tau_p"], TINY.shields, rtol=1e-8)
    assert p["tau_f"][-1] == pytest.approx(TINY.shields, rel=1e-9)
    # the reference height is where phi = phi_b / 2
    assert np.interp(0.0, p["z"], p["phi"]) == pytest.approx(s["phi_bed"] / 2, rel=0.02)


def test_both_sides_of_the_fluid_budget_agree_in_a_transport_run(tiny_result):
    """What the grains received (drag + Archimedes, summed over them every record) and what
    the column's cell data took from the fluid agree on time average within their
    statistical error, and both carry the imposed stress rho_f u_*^2 = Shields (Eq. 16).
    In a steady state the base takes it all from the mobile grains."""
    s = read_result(tiny_result).summary
    assert abs(s["fluid_force_mismatch"]) < 3 * s["fluid_force_mismatch_err"] + 1e-3 * TINY.shields
    assert s["fluid_force_grains"] == pytest.approx(TINY.shields, rel=0.02)
    # the rest, tau_f(zlo), goes into the bed below the column (here a few 1e-3: a 6 d bed creeps)
    assert s["fluid_force_column"] == pytest.approx(TINY.shields, rel=0.02)
    # contacts: the base's share balances the fluid, and mobile + base contact forces cancel
    assert s["contact_force_base"] == pytest.approx(s["fluid_force_grains"], abs=4 * s["contact_force_base_err"])
    assert s["contact_force_base"] + s["contact_force_mobile"] == pytest.approx(0.0, abs=1e-9)


def test_flux_density_integrates_to_the_saturated_flux(tiny_result):
    """Eq. 29 and the profile it is the integral of: the time average of sum V u per bin
    (exact per sample, see test_analysis).  The tiny run records the flux and samples the
    bins on the same steps (every fluid update); the grain profiles average the profile
    records whose interval lies inside [t_steady, t_end], so the flux averaged over the same
    samples equals the integral to the files' precision (it was 1-13% short before issue 7).
    That window starts up to one profile interval after t_steady (0.57 sqrt(d/g) here)."""
    from sedtrans.records import intervals
    iv = intervals(TINY.resolved.timestep, TINY.resolved.update_every, QUICK)
    assert iv.timeseries == TINY.resolved.update_every  # one flux record per bin sample
    r = read_result(tiny_result)
    g = r.grain_profiles
    width = g["z"][1] - g["z"][0]
    s = r.summary
    t, q = r.timeseries["t"], r.timeseries["q"]
    # the profile records whose whole interval lies in [t_steady, t_end], and their samples
    prof = iv.profile * TINY.resolved.timestep
    first = math.ceil((s["t_steady"] + prof) / prof - 1e-9) * prof - prof
    last = math.floor(s["t_end"] / prof + 1e-9) * prof
    same = (t > first + 1e-9) & (t <= last + 1e-9)
    assert np.sum(g["flux_density"]) * width == pytest.approx(np.mean(q[same]), rel=1e-5)
    # and so, within its error, the reported q_sat (which also counts the record at t_steady)
    assert abs(np.sum(g["flux_density"]) * width - s["q_sat"]) < 2 * s["q_sat_err"]


def test_recorded_sums_are_those_of_the_snapshot_grains(tiny_result):
    """compute transport/grain's columns, summed by the deck, against the same sums taken
    here from the snapshots (every grain's radius, height and velocity, stored as float32)
    at the steps they share: V u, u, u^2, V u^2, V w^2, V, and the sums over the grains
    above the cut, which must be those of the highest k grains for one k."""
    r = read_result(tiny_result)
    ts, snap = r.timeseries, r.snapshots()
    vol = 4.0 / 3.0 * np.pi * snap["radius"].astype(float) ** 3
    checked = 0
    for k, t in enumerate(snap["t"]):
        i = int(np.argmin(np.abs(ts["t"] - t)))
        if abs(ts["t"][i] - t) > 1e-9:
            continue
        u, w, z = (snap[c][k].astype(float) for c in ("vx", "vz", "z"))
        scale = np.sum(vol * u * u) + 1.0
        for name, value in (("sum_volume_u", vol * u), ("sum_u", u), ("sum_u2", u * u),
                            ("sum_volume_u2", vol * u * u), ("sum_volume_w2", vol * w * w), ("sum_volume", vol)):
            assert ts[name][i] == pytest.approx(np.sum(value), rel=1e-5, abs=1e-6 * scale), name
        top = np.argsort(-z)
        cum_u, cum_u2 = np.concatenate([[0.0], np.cumsum(u[top])]), np.concatenate([[0.0], np.cumsum((u * u)[top])])
        # the k whose sums match both (u^2 alone cannot tell apart two k that differ by a
        # grain with |u| ~ 1e-3, whose u^2 is below the tolerance)
        def close(a, b):
            return np.abs(a - b) <= np.maximum(1e-5 * np.abs(b), 1e-6 * scale)
        both = np.flatnonzero(close(ts["sum_u2_above"][i], cum_u2) & close(ts["sum_u_above"][i], cum_u))
        assert len(both) > 0, (ts["sum_u_above"][i], ts["sum_u2_above"][i])
        # the cut is inside the bed: some grains above, most below
        assert all(0 < n < len(z) for n in both)
        checked += 1
    assert checked >= 3


def test_grains_of_a_planar_bed_stay_in_their_plane(tiny_result):
    """No force or velocity ever gets a y component: after the run every centre is still
    at y = width / 2 exactly."""
    snap = read_result(tiny_result).snapshots()
    assert np.all(snap["y"] == np.float32(TINY.width / 2))


def test_contact_forces_add_up_to_zero_after_a_sheared_run(tiny_result, tmp_path):
    """The bed of the transport run (many neighbour-list rebuilds), frozen without fluid:
    contact forces cancel to round-off, so no contact history was corrupted."""
    from sedtrans import decks, engine, rawio
    seg = sorted(p for p in (tiny_result.parent / "segments").iterdir() if (p / "segment.restart").exists())[-1]
    decks.write_deck(tmp_path / "frozen.in", "static_bed.in",
                     {"restart_in": str(seg / "segment.restart"), "steps": 100, "fluid": 0, "zlo": 0.5})
    engine.run_deck("frozen.in", tmp_path)
    log = (tmp_path / "log.liggghts").read_text()
    assert "Neighbor list builds" in log
    _, allfx = rawio.read_ave_time_columns(tmp_path / "static_bed_allfx.txt", ["c_allfx"])
    assert np.all(np.abs(allfx["c_allfx"]) < 1e-9)
    seglog = (seg / "log.liggghts").read_text()
    rebuilds = int(re.search(r"Neighbor list builds = (\d+)", seglog).group(1))
    assert rebuilds > 10  # 13 in the tiny run (layout-4 bed)


def test_finished_run_is_not_run_again(tiny_result, cache):
    before = tiny_result.stat().st_mtime_ns
    again = run_scene(TINY, QUICK, tiny_result.parent, progress=False, cache=cache)
    assert again == tiny_result and again.stat().st_mtime_ns == before


def test_segments_of_an_older_recording_are_not_joined(tiny_result, tmp_path):
    """A segment recorded before a budget column existed (here: without the fluid force on
    frozen grains) is refused by name, not joined with zeros or shifted columns."""
    import shutil
    from sedtrans.segments import RunStore, StoreError
    run = tmp_path / "old"
    shutil.copytree(tiny_result.parent, run)
    seg = sorted((run / "segments").iterdir())[0] / "data.npz"
    with np.load(seg) as npz:
        data = {k: npz[k] for k in npz.files if k != "ts_fluid_force_held"}
    np.savez_compressed(seg, **data)
    with RunStore(run) as store:
        store.open_segments()
        with pytest.raises(StoreError, match=r"0000/data.npz: recorded without ts_fluid_force_held"):
            store.load()


def test_run_directory_of_another_scene_is_refused(tiny_result, cache):
    other = TINY.replace(shields=0.4, seed=1)
    with pytest.raises(RuntimeError, match="holds a run of another scene"):
        run_scene(other, QUICK, tiny_result.parent, progress=False, cache=cache)


def _cli(args, env=None, **kw):
    return subprocess.Popen([sys.executable, "-m", "sedtrans.cli", *args], env={**os.environ, **(env or {})},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _liggghts_in(run_dir: Path):
    """PIDs of LIGGGHTS processes working inside run_dir."""
    pids = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cwd = os.readlink(proc / "cwd")
            exe = os.readlink(proc / "exe")
        except OSError:
            continue
        if exe.endswith("liggghts") and cwd.startswith(str(run_dir)):
            pids.append(int(proc.name))
    return pids


TINY_ARGS = ["run", "--density-ratio", "2", "--shields", "0.3", "--param", "length=12", "--param", "bed_depth=6",
             "--param", "column_depth=4", "--param", "seed=4", "--min-average-time", "0", "--max-time", "14", "--average-time", "6", "--min-transient", "2",
             "--segment-time", "4", "--block-time", "0.5", "--snapshot-interval", "1", "--profile-interval", "0.5",
             "--no-plot", "--no-progress"]


def test_killed_run_leaves_no_result_and_resumes_to_the_same_answer(tmp_path, tiny_result, cache):
    out = tmp_path / "killed"
    env = {"SEDTRANS_CACHE": str(cache)}
    proc = _cli([*TINY_ARGS, "--out", str(out)], env=env)
    killed = False
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        state = out / "state.json"
        if state.exists() and json.loads(state.read_text())["segments"]:
            pids = _liggghts_in(out)
            if pids:
                for pid in pids:
                    os.kill(pid, signal.SIGKILL)
                killed = True
                break
        time.sleep(0.02)
    assert killed, "the run finished before LIGGGHTS could be killed"
    proc.communicate(timeout=60)
    assert proc.returncode == 1
    assert not (out / "result.h5").exists() and not (out / "result.h5.tmp").exists()
    done_before = json.loads((out / "state.json").read_text())["segments"]
    # rerun: continues from the last completed segment and completes
    proc = _cli([*TINY_ARGS, "--out", str(out)], env=env)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    assert json.loads((out / "state.json").read_text())["segments"][:len(done_before)] == done_before
    # serial LIGGGHTS from the same restart files is deterministic: same answer as the uninterrupted run
    a, b = read_result(out / "result.h5").summary, read_result(tiny_result).summary
    assert a["q_sat"] == pytest.approx(b["q_sat"], rel=1e-12)
    assert a["n"] == pytest.approx(b["n"], rel=1e-12)


def test_killed_driver_loses_nothing(tmp_path, cache):
    """SIGKILL to the Python driver itself, mid-run: the rerun completes."""
    out = tmp_path / "driver"
    env = {"SEDTRANS_CACHE": str(cache)}
    proc = _cli([*TINY_ARGS, "--out", str(out)], env=env, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        state = out / "state.json"
        if state.exists() and len(json.loads(state.read_text())["segments"]) >= 1:
            os.killpg(proc.pid, signal.SIGKILL)
            break
        time.sleep(0.02)
    proc.communicate(timeout=60)
    assert not (out / "result.h5").exists()
    proc = _cli([*TINY_ARGS, "--out", str(out)], env=env)
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    assert read_result(out / "result.h5").summary["q_sat"] > 0


def test_one_and_two_ranks_give_statistically_indistinguishable_flux(tmp_path, tiny_result, cache):
    """Within 2 combined standard errors (the runs are deterministic, so this is a fixed
    outcome for a given code, not a 5% gamble per run)."""
    two = run_scene(TINY, RunControl(**{**QUICK.to_dict(), "nprocs": 2}), tmp_path / "np2", progress=False,
                    cache=cache)
    a, b = read_result(tiny_result).summary, read_result(two).summary
    assert abs(a["q_sat"] - b["q_sat"]) < 2 * math.hypot(a["q_sat_err"], b["q_sat_err"])


@pytest.mark.parametrize("args,message", [
    (["--density-ratio", "0.5", "--shields", "0.3"], "density_ratio = 0.5 is out of range: must be > 1"),
    (["--density-ratio", "2", "--shields", "-1"], "shields = -1.0 is out of range: must be >= 0"),
    (["--density-ratio", "2", "--shields", "0.3", "--reynolds", "0"], "reynolds = 0.0 is out of range"),
    (["--density-ratio", "2", "--shields", "0.3", "--param", "width=0.5"], "width = 0.5 is out of range"),
    (["--density-ratio", "2", "--shields", "0.3", "--param", "geometry=periodic", "--param", "width=1.3"],
     "width = 1.3 is out of range: must be >= 2 x the largest grain diameter"),
    (["--density-ratio", "2", "--shields", "0.3", "--param", "colour=red"], "unknown parameter colour = 'red'"),
    (["--density-ratio", "2", "--shields", "0.3", "--max-time", "-5"], "max_time = -5.0 is out of range"),
    (["--density-ratio", "2", "--shields", "0.3", "--param", "fluid_forces_every=10"],
     "fluid_forces_every = 10: the parameter fluid_forces_every was retired (it held the fluid at each grain"),
    (["--density-ratio", "2", "--shields", "0.3", "--param", "fluid_sample_offset=false"],
     "the parameter fluid_sample_offset was retired (the fix offsets the samples by itself"),
    (["--density-ratio", "2", "--shields", "0.3", "--param", "fluid_sample=7"],
     "fluid_sample = 7 is out of range (fix rans/column: update = 90 must be a multiple of sample = 7"),
])
def test_bad_parameter_gives_one_clear_line_and_exit_status_2(tmp_path, args, message):
    proc = _cli(["run", *args, "--out", str(tmp_path / "x")])
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 2
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0]
    assert not (tmp_path / "x").exists()


def test_a_run_directory_in_use_is_refused(tmp_path, cache):
    import fcntl
    out = tmp_path / "busy"
    out.mkdir()
    with open(out / ".lock", "w") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        with pytest.raises(RuntimeError, match="in use by another sedtrans process"):
            run_scene(TINY, QUICK, out, progress=False, cache=cache)


# ---------------------------------------------------------------------------
# the deck <-> reader contract (sedtrans.records): by name, never by position

def test_reordered_records_give_the_same_result(tiny_result, tmp_path, cache, monkeypatch):
    """Every recorded list rendered into the deck in reverse order: the readers find each
    column by name, and the (deterministic) run gives the very same summary."""
    from sedtrans import records
    for name in ("SUMS", "EXTRA_TIMESERIES", "BUDGET", "GRAIN_PROFILE"):
        monkeypatch.setattr(records, name, tuple(reversed(getattr(records, name))))
    monkeypatch.setattr(records, "SNAPSHOT", tuple(reversed(records.SNAPSHOT)))
    monkeypatch.setattr(records, "PROGRESS", tuple(reversed(records.PROGRESS)))
    again = read_result(run_scene(TINY, QUICK, tmp_path / "reordered", progress=False, cache=cache)).summary
    first = read_result(tiny_result).summary
    assert set(again) == set(first)
    for k in first:
        assert again[k] == first[k] or (np.isnan(again[k]) and np.isnan(first[k])), k


def test_a_column_missing_from_the_deck_is_named(tmp_path, cache, monkeypatch):
    from sedtrans import deckvalues, rawio
    original = deckvalues.transport_values

    def without_one(*args, **kwargs):
        values = original(*args, **kwargs)
        values["ts_values"] = [v for v in values["ts_values"] if v != "c_sums[3]"]
        return values

    monkeypatch.setattr("sedtrans.run.transport_values", without_one)
    with pytest.raises(rawio.RawFileError, match=r"seg_timeseries.txt: no column c_sums\[3\]"):
        run_scene(TINY, QUICK, tmp_path / "missing", progress=False, cache=cache)


def _ar1_flux(duration: float, tau: float, mean: float = 0.5, rel: float = 0.05, seed: int = 1):
    """A steady flux series sampled every 0.1: mean x (1 + rel AR(1) of correlation time tau)."""
    from scipy import signal
    rng = np.random.default_rng(seed)
    rho = math.exp(-0.1 / tau)
    n = int(duration / 0.1)
    x = signal.lfilter([1.0], [1.0, -rho], rng.standard_normal(n) * math.sqrt(1 - rho * rho))
    return np.arange(n) * 0.1, mean * (1.0 + rel * x)


def test_the_error_target_stops_only_on_a_plateau():
    """The stop rule (run._plan) on a steady AR(1) flux (tau = 0.5, 5% noise): after 100 of
    averaging the error is far within 2% but its blocking has a plateau only from ~160
    (32 blocks of 10 correlation times): before, the run asks for twice the averaging; after,
    it stops on the target."""
    from dataclasses import replace
    from sedtrans import blocking
    from sedtrans.run import _plan
    control = replace(RunControl(), min_transient=0.0, min_average_time=0.0, block_time=1.0)
    t, q = _ar1_flux(1000.0, 0.5)
    short = t < 40.0
    t0, goal, reason = _plan(t[short], q[short], 40.0, control)
    assert t0 == 0.0 and reason is None and not blocking.window(t[short], q[short], t0, 40.0).plateau
    assert goal == pytest.approx(80.0)
    t0, goal, reason = _plan(t, q, 1000.0 - 1e-6, control)
    w = blocking.window(t, q, t0, 1000.0)
    assert w.plateau and w.error <= 0.02 * w.mean and reason == "target_error"


def test_error_target_waits_for_the_minimum_averaging_time():
    """With min_average_time, a target met on a plateau does not stop the run before that long
    after steadiness (the default 200 sqrt(d/g) is for the flux's slow wander at the paper's size)."""
    from dataclasses import replace
    from sedtrans.run import _plan
    control = replace(RunControl(), min_transient=0.0, min_average_time=900.0, block_time=1.0)
    t, q = _ar1_flux(1000.0, 0.5)
    early = t < 500.0
    assert _plan(t[early], q[early], 500.0, control)[2] is None
    assert _plan(t, q, 1000.0 - 1e-6, control)[2] == "target_error"


def test_a_run_whose_error_has_no_plateau_goes_on_to_max_time(tmp_path, cache, capsys):
    """The tiny scene's flux is correlated over ~3 sqrt(d/g): in 40 its blocking has no plateau,
    so even a loose target (8%) does not stop it; the result says so."""
    from dataclasses import replace
    control = replace(QUICK, target_error=0.08, max_time=40.0, segment_time=4.0, snapshot_interval=1.0)
    r = read_result(run_scene(TINY, control, tmp_path / "target", progress=False, cache=cache))
    assert r.attrs["stop_reason"] == "max_time" and r.summary["t_end"] >= control.max_time - 1e-6
    assert not r.attrs["q_sat_plateau"] and r.attrs["q_sat_correlation_time"] > 0.5
    from sedtrans import cli
    capsys.readouterr()
    assert cli.main(["show", str(r.path)]) == 0
    assert "q_sat error: no blocking plateau, so a lower bound" in capsys.readouterr().out


def test_the_summary_says_whether_the_error_reached_its_plateau_and_the_correlation_time(tmp_path, capsys):
    """What `sedtrans run`, `show` and `make demo` print of q_sat's error: with a plateau the
    correlation time; without one that the error is a lower bound and the correlation time at
    least that, with the window a plateau needs (blocks of 10 of them, 32 blocks: 320)."""
    from sedtrans import cli
    assert cli.error_line({"q_sat_plateau": True, "q_sat_correlation_time": 3.14159}) == \
        "  q_sat error: blocking plateau reached; correlation time 3.14 sqrt(d/g)"
    line = cli.error_line({"q_sat_plateau": False, "q_sat_correlation_time": 2.306})
    assert "no blocking plateau, so a lower bound" in line and ">= 2.31 sqrt(d/g)" in line and "~320 " in line
    assert cli.error_line({"status": "steady"}) == ""  # a result without the two attributes: no line


# ---------------------------------------------------------------------------
# skipping the deep bed; starting from another run's state

#: beds of the paired comparisons: one pair is not enough, a tiny run's blocking error
#: understates its spread
PAIR_SEEDS = (2, 3, 4, 5)


@pytest.fixture(scope="module")
def default_runs(tiny_result, tmp_path_factory, cache):
    """The tiny scene at the defaults on each bed of PAIR_SEEDS (TINY's own: tiny_result)."""
    from dataclasses import replace
    out = tmp_path_factory.mktemp("defaults")
    runs = {}
    for seed in PAIR_SEEDS:
        scene = replace(TINY, seed=seed)
        runs[seed] = read_result(tiny_result if scene == TINY else
                                 run_scene(scene, QUICK, out / f"s{seed}", progress=False, cache=cache))
    return runs


def _paired_differences_agree(default_runs, changed: dict, where, cache) -> list:
    """q_sat of the tiny scene with ``changed`` against the defaults, bed by bed: the mean
    paired difference within three standard errors of the differences."""
    diffs, results = [], []
    for seed, base in default_runs.items():
        r = read_result(run_scene(TINY.replace(seed=seed, **changed), QUICK, where / f"s{seed}", progress=False,
                                  cache=cache))
        diffs.append(r.summary["q_sat"] - base.summary["q_sat"])
        results.append(r)
    assert min(x.summary["q_sat"] for x in (*default_runs.values(), *results)) > 0.1  # every bed transports
    assert abs(np.mean(diffs)) < 3 * np.std(diffs, ddof=1) / math.sqrt(len(diffs)), diffs
    return results


def test_a_frozen_deep_bed_gives_the_same_flux(default_runs, tmp_path, cache):
    """Grains more than 2 d below the surface held at rest (not integrated, no contacts
    among themselves): over four beds the flux agrees with the runs where everything moves,
    within three standard errors of the mean paired difference, and the frozen grains did
    not move.  One pair is not enough: a tiny run's blocking error understates its spread
    (on layout-4 beds at t_c/25, seeds 1-4 gave q_sat 0.33-0.47 at +-0.006-0.034 and paired
    differences -0.098, -0.074, +0.028, -0.019)."""
    frozen = _paired_differences_agree(default_runs, {"frozen_depth": 2.0}, tmp_path, cache)
    for r, base in zip(frozen, default_runs.values()):
        # the contact budget closes with a frozen bed too: what the mobile grains' contacts
        # put on the fixed set (base and frozen grains, summed by the fixed group's own
        # compute) is what the fix summed over the mobile grains (vector 6), once the fluid's
        # force on the frozen grains (vector 7) is taken out; it is small but not zero
        s = r.summary
        assert s["contact_force_base"] + s["contact_force_mobile"] == pytest.approx(0.0, abs=1e-9)
        assert s["contact_force_base"] == pytest.approx(s["fluid_force_grains"], abs=4 * s["contact_force_base_err"])
        held = r.timeseries["fluid_force_held"]
        assert np.all(np.isfinite(held)) and np.any(held != 0.0)
        total = np.mean(r.timeseries["drag_grains"] + r.timeseries["archimedes_grains"])
        assert np.mean(np.abs(held)) < 1e-2 * total  # 2-4 d below the surface the fluid is nearly at rest
        assert np.all(base.timeseries["fluid_force_held"] == 0.0)  # nothing is held without frozen grains
    r = frozen[-1]
    snap = r.snapshots()
    deep = snap["z"][0] < -2.5        # well inside the frozen zone at every segment
    assert deep.sum() > 20
    assert np.all(snap["vx"][:, deep] == 0.0) and np.all(np.ptp(snap["z"][:, deep], axis=0) == 0.0)


def test_a_run_can_start_from_the_final_state_of_another(tiny_result, tmp_path, cache):
    """A walk down in Shields number: the second run starts from the first one's grains
    and fluid (not from rest), and its result says so."""
    from dataclasses import replace
    lower = replace(TINY, shields=0.2)
    path = run_scene(lower, QUICK, tmp_path / "down", progress=False, cache=cache, start_from=tiny_result.parent)
    r, first = read_result(path), read_result(tiny_result)
    assert r.attrs["start_from"] == str(tiny_result.parent.resolve())
    assert r.attrs["start_from_shields"] == TINY.shields
    assert read_result(tiny_result).attrs["start_from"] == "bed at rest"
    # the first record is the other run's last state, exactly: its grains were moving
    assert r.timeseries["t"][0] == 0.0
    assert r.timeseries["sum_u"][0] == pytest.approx(first.timeseries["sum_u"][-1], rel=1e-12)
    assert first.timeseries["sum_u"][-1] > 10 * abs(first.timeseries["sum_u"][0])


def test_a_run_cannot_start_from_a_run_on_another_bed(tiny_result, tmp_path, cache):
    from dataclasses import replace
    other = replace(TINY, seed=3)
    with pytest.raises(RuntimeError, match="its bed differs"):
        run_scene(other, QUICK, tmp_path / "x", progress=False, cache=cache, start_from=tiny_result.parent)


def test_a_run_can_go_on_at_another_time_step(tiny_result, tmp_path, cache):
    """The same grains at another time step (a state reached at one dt, continued at
    another): accepted, started from the other run's last state, at its own dt."""
    finer = TINY.replace(steps_per_contact=2 * TINY.numerics.steps_per_contact)
    path = run_scene(finer, QUICK, tmp_path / "finer", progress=False, cache=cache, start_from=tiny_result.parent)
    r, first = read_result(path), read_result(tiny_result)
    assert r.attrs["timestep"] == pytest.approx(first.attrs["timestep"] / 2, rel=1e-12)
    assert r.timeseries["sum_u"][0] == pytest.approx(first.timeseries["sum_u"][-1], rel=1e-12)


def test_the_default_hold_keeps_the_flux_and_budget_of_every_step(tiny_result, tmp_path, cache):
    """The default hold (the whole fluid force evaluated every 15 steps, 0.064 t_d, sampled
    every 30 steps, 15 steps before the multiples) against the paper's every-step scheme
    (fluid_hold 1) on the tiny scene: the same flux within the statistical errors, and both
    sides of the fluid budget agree in each."""
    assert (TINY.resolved.hold_every, TINY.resolved.sample_every) == (15, 30)
    every_step = TINY.replace(fluid_hold=1)
    assert (every_step.resolved.hold_every, every_step.resolved.sample_every) == (1, 10)
    r = read_result(run_scene(every_step, QUICK, tmp_path / "every", progress=False, cache=cache))
    a, b = read_result(tiny_result).summary, r.summary
    assert abs(a["q_sat"] - b["q_sat"]) < 3 * math.hypot(a["q_sat_err"], b["q_sat_err"])
    for s in (a, b):
        assert abs(s["fluid_force_mismatch"]) < 3 * s["fluid_force_mismatch_err"] + 1e-3 * TINY.shields


#: Every skip of the defaults off at once: t_c/50, the fix's own solve and sample intervals,
#: the fluid force every step, a thin skin, no frozen bed, a poured bed.
EVERY_SKIP_OFF = {"steps_per_contact": 50.0, "frozen_depth": None, "column_depth": 5.0, "fluid_update": 100,
                  "fluid_sample": 10, "grid_fraction": None, "fluid_window": None, "neighbor_skin": 0.3,
                  "fluid_hold": 1, "bed_unit": None}


def test_with_every_skip_off_the_flux_is_the_same(default_runs, tmp_path, cache):
    """Every skip off at once (:data:`EVERY_SKIP_OFF`): on four beds the same flux as the
    defaults (the mean paired difference within three standard errors of the differences;
    each bed is settled at its run's time step, so the pairs share the grains and the
    initial packing, not the settled positions), and the fluid budget still closes."""
    for b in _paired_differences_agree(default_runs, EVERY_SKIP_OFF, tmp_path, cache):
        s = b.summary
        assert abs(s["fluid_force_mismatch"]) < 3 * s["fluid_force_mismatch_err"] + 1e-3 * TINY.shields


def test_a_long_bed_built_from_copies_is_statistically_the_same(tmp_path):
    """A 48 d bed from two copies of a settled 24 d bed, settled again: it keeps the packing
    and surface of its copy, and differs from a poured 48 d bed no more than two small beds
    differ from each other (a 24 d x 6 d planar bed's phi_b varies by a few per cent between
    seeds: 0.556 and 0.574 here); both at rest."""
    from dataclasses import replace
    from sedtrans.bed import prepare_bed
    poured_scene = TINY.replace(length=48.0, bed_unit=None)
    poured = prepare_bed(poured_scene, cache=tmp_path)
    copied = prepare_bed(poured_scene.replace(bed_unit=24.0), cache=tmp_path)
    assert copied.info["copies"] == 2 and poured.info["copies"] == 1
    unit = prepare_bed(replace(poured_scene, length=24.0, height=poured_scene.box_height), cache=tmp_path)
    assert copied.info["n_mobile"] == 2 * unit.info["n_mobile"]
    assert copied.info["phi_bed"] == pytest.approx(unit.info["phi_bed"], rel=2e-3)
    assert copied.surface == pytest.approx(unit.surface, abs=0.05)
    assert copied.info["n_mobile"] == pytest.approx(poured.info["n_mobile"], rel=0.01)
    assert copied.info["phi_bed"] == pytest.approx(poured.info["phi_bed"], rel=0.06)
    assert copied.surface == pytest.approx(poured.surface, abs=0.6)
    assert copied.info["ke_per_grain"] < 1e-6 and copied.info["settle_time"] < poured.info["settle_time"]


def test_the_cli_run_can_start_from_another_run(tmp_path, tiny_result, cache):
    out = tmp_path / "cont"
    proc = _cli([*TINY_ARGS, "--out", str(out), "--start-from", str(tiny_result.parent)],
                env={"SEDTRANS_CACHE": str(cache)})
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    r, first = read_result(out / "result.h5"), read_result(tiny_result)
    assert r.attrs["start_from"] == str(tiny_result.parent.resolve())
    # its first record is the other run's last state
    assert r.timeseries["sum_u"][0] == pytest.approx(first.timeseries["sum_u"][-1], rel=1e-12)
    # a directory that is not a run is refused, naming it
    proc = _cli([*TINY_ARGS, "--out", str(tmp_path / "x"), "--start-from", str(tmp_path)],
                env={"SEDTRANS_CACHE": str(cache)})
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode != 0 and str(tmp_path) in stderr
