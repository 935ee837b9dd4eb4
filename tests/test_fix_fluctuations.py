"""fix rans/column's turbulent fluctuations (``fluctuations on SEED``) inside LIGGGHTS: light
grains in a clear fluid against the model's own walk and statistics (rans_column_fluct.h,
sedtrans.fluct), the fluctuating drag in the momentum budget, and fluctuations that depend on
neither the number of ranks nor a restart."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

#: these run LIGGGHTS scenes (seconds each): slow, and still part of make test
pytestmark = pytest.mark.slow

from sedtrans import decks, engine, rawio, units
from sedtrans.bed import prepare_bed
from sedtrans.column import Column, ColumnGrid, ColumnParams
from sedtrans.fluct import FluctParams, FluctProfile, initial_state, taylor_dispersion
from sedtrans.scene import Scene

#: inputs/tracers.in's column in wall units (nu = u_* = d = 1): the log layer from z ~ 30
#: to the top, where sigma_z = 1.27 u_* and T_L = 0.25 z/u_*
WALL = {"nu": 1.0, "ustar": 1.0, "height": 2000.0, "dz": 0.2, "fine": 5.0, "stretch": 1.05, "dzmax": 10.0}
#: the release height: z+ = 300, T_L = 75 against the grains' drag relaxation time t_d = 1/18
#: (a grain of mass 1 at the Stokes drag 3 pi rho_f nu d = 18 of s = 1: Eqs. 3-4 at R_u -> 0)
Z0 = 300.0
T_DRAG = 1.0 / 18.0
SEED = 7


def _wall_profile(s=1.0):
    """The fix's clear-fluid column (solved before the grains are released; they barely touch it:
    checked) and its fluctuations."""
    params = ColumnParams(rho=units.GRAIN_DENSITY / s, nu=WALL["nu"], ustar=WALL["ustar"])
    col = Column(params, ColumnGrid(0.0, WALL["height"], WALL["dz"], WALL["fine"], WALL["stretch"], WALL["dzmax"]))
    prof = col.solve()
    return col, prof, FluctProfile.from_column(col)


def _tracers(where, nprocs=1, **values):
    """Run inputs/tracers.in in ``where``; its dump as a list of snapshots (sorted by id)."""
    where.mkdir(parents=True, exist_ok=True)
    col, _, _ = _wall_profile()
    vals = {**WALL, "z0": Z0, "u0": float(col.velocity(Z0)), "seed": SEED, **values}
    decks.write_deck(where / "tracers.in", "tracers.in", vals)
    engine.run_deck("tracers.in", where, nprocs=nprocs, log_name="log.tracers")
    return list(rawio.iter_dump(where / "tracers.dump"))


_RUNS: dict = {}


def _released(tmp_path_factory, hold):
    """2025 grains (45 x 45, 2 d apart) released at z+ = 300 for 5000 steps of 0.01 (50 = 0.67 T_L), every 100 dumped."""
    if hold not in _RUNS:
        where = tmp_path_factory.mktemp(f"tracers_hold{hold}")
        _RUNS[hold] = (_tracers(where, side=45, steps=5000, hold=hold, sample=10), where)
    return _RUNS[hold]


def _model_walk(fp, z, tags, steps, dt, hold, every, lid=None, mirror=True):
    """The model's own tracers (sedtrans.fluct, the same draws as the fix: seed, atom tag, step)
    from heights z at step 0: one update every ``hold`` steps at index = the step, moving by
    w' over the hold; with a ``lid``, a tracer above it mirrored below it, with its w' when
    ``mirror`` (the fix's rule, its README: keyword lid).  Heights every ``every`` steps."""
    eta = initial_state(SEED, tags, 0)
    w = fp.local(z)["sigma"][:, 2] * eta[:, 2]  # the first state's w' (not advanced at step 0)
    z = np.array(z, float)
    out = {0: z.copy()}
    for step in range(0, steps, hold):
        if step > 0:
            eta, v = fp.advance(z, hold * dt, SEED, tags, step, eta)
            w = v[:, 2]
        z = z + w * hold * dt
        if lid is not None:
            above = z > lid
            z[above] = 2.0 * lid - z[above]
            w[above] = -w[above]
            if mirror:
                eta[above, 2] = -eta[above, 2]
        if (step + hold) % every == 0:
            out[step + hold] = z.copy()
    return out


@pytest.mark.parametrize("hold", [1, 2])
def test_light_grains_follow_the_models_own_tracers(tmp_path_factory, hold):
    """Grains of s = 1 whose drag relaxation time t_d = 0.056 is 1/1300 of T_L are carried by
    w' as the model's own inertia-free tracers are, draw for draw (sedtrans.fluct: the same
    seed, tag and index, advanced once per evaluation over the hold): each grain's height
    after 50 = 0.67 T_L is its tracer's to within the lag of a first-order response, |w'| (t_d
    + hold dt): rms under 2 sigma_z (t_d + hold dt) = 0.17 and 0.19 (measured 0.05 and 0.044,
    largest 0.17 and 0.15), while the heights themselves spread by ~sigma_z t = 60.  The
    tracers of other grains (a negative control) are as far apart as the spread."""
    snaps, where = _released(tmp_path_factory, hold)
    col, prof, fp = _wall_profile()
    first, last = snaps[0], snaps[-1]
    assert first["step"] == 0 and last["step"] == 5000
    # the grains barely disturbed the column they sample (100 d^2 of box each: they took ~1e-5
    # of the stress)
    steps, _, table = rawio.read_fluid_profiles(where / "tracers_profile.txt")
    np.testing.assert_allclose(table["u"][-1], prof.u, rtol=1e-4, atol=1e-9)
    tags = first["id"].astype(np.uint64)
    walk = _model_walk(fp, first["z"], tags, 5000, 0.01, hold, 100)
    sigma_z = 1.27 * WALL["ustar"]
    lag = sigma_z * (T_DRAG + hold * 0.01)
    spread = np.std(last["z"] - first["z"])
    assert spread > 0.5 * sigma_z * 50.0
    for snap in snaps[1:]:
        err = snap["z"] - walk[snap["step"]]
        assert np.sqrt(np.mean(err**2)) < 2.0 * lag, snap["step"]
    # a negative control: the tracers of another seed
    other = np.random.default_rng(0).permutation(len(tags))
    assert np.sqrt(np.mean((last["z"] - walk[5000][other]) ** 2)) > 0.5 * spread


def test_light_grains_have_the_models_velocity_variance_and_lifetime(tmp_path_factory):
    """The vertical velocity of the grains released at z+ = 300: its variance over every grain
    and every dumped step from t = 1 on (>> t_d) is sigma_z^2 at each grain's height, less the
    first-order response's filter T_L/(T_L + t_d) (= 0.9992), within 4 standard errors (from the
    grains' own time means, independent grains: 2.5%; measured 1.0032); its autocorrelation
    over lags of 10 to 40 (0.14 to 0.55 T_L) is exp(-lag/T_L) with T_L = 72.6 (0.25 (z0 - 7)/u_*),
    within 4 standard errors of a correlation of N grains, sqrt((1 + R^2)/N) = 0.026-0.029
    (measured within 0.01; a T_L wrong by 2 either way misses by 7 to 9 errors at lag 40); and
    the grains' mean square displacement is Taylor's (the model's own, 2 sigma^2 T_L [t - T_L
    (1 - e^{-t/T_L})] at z0's sigma_z and T_L) within 4 standard errors (measured 3237 against
    3219 +- 97): at t = 0.69 T_L the ballistic part dominates (T_L enters at 23%), and the
    grains move by 57 rms (19% of z0) up and down, so T_L's change with height shifts the mean
    square displacement at second order only (under 1%, against the 3% error)."""
    snaps, _ = _released(tmp_path_factory, 1)
    _, _, fp = _wall_profile()
    first = snaps[0]
    later = [s for s in snaps if s["step"] >= 100]
    ratio = np.array([(s["vz"] / fp.local(s["z"])["sigma"][:, 2]) ** 2 for s in later])  # (times, grains)
    n = ratio.shape[1]
    per_grain = ratio.mean(axis=0)
    t_l = float(fp.lifetime(Z0))
    assert t_l == pytest.approx(0.25 * (Z0 - 7.0), rel=0.01)  # l = kappa (z - 7) there (Eq. 20 above the buffer layer)
    expected = t_l / (t_l + T_DRAG)
    se = per_grain.std(ddof=1) / math.sqrt(n)
    assert abs(per_grain.mean() - expected) < 4.0 * se
    assert se < 0.03
    # autocorrelation from t = 1 (the grains relaxed to the fluid's w')
    v0 = later[0]["vz"]
    for snap in later[10::10]:
        lag = (snap["step"] - later[0]["step"]) * 0.01
        r = np.mean(v0 * snap["vz"]) / math.sqrt(np.mean(v0**2) * np.mean(snap["vz"] ** 2))
        expected_r = math.exp(-lag / t_l)
        assert abs(r - expected_r) < 4.0 * math.sqrt((1 + expected_r**2) / n), lag
    # dispersion from the release
    last = snaps[-1]
    t = last["step"] * 0.01
    dz2 = (last["z"] - first["z"]) ** 2
    sigma_z0 = float(fp.local(Z0)["sigma"][2])
    assert dz2.mean() == pytest.approx(float(taylor_dispersion(t, sigma_z0, t_l)), abs=4.0 * dz2.std() / math.sqrt(n))


@pytest.mark.parametrize("hold", [1, 2])
def test_fluctuations_are_the_same_on_one_and_two_ranks(tmp_path, hold):
    """200 grains over 300 steps on 1 and 2 MPI ranks (the grains split between them): each
    grain's draws are a pure function of (seed, tag, step) and its state travels with it, so
    the trajectories can differ by the round-off of the column's sums over the ranks only (the
    tolerance; measured: the same bits)."""
    one = _tracers(tmp_path / "np1", side=14, steps=300, every=100, hold=hold)
    two = _tracers(tmp_path / "np2", nprocs=2, side=14, steps=300, every=100, hold=hold)
    assert [s["step"] for s in one] == [0, 100, 200, 300]
    for a, b in zip(one, two):
        np.testing.assert_array_equal(a["id"], b["id"])
        for k in ("z", "vx", "vy", "vz"):
            np.testing.assert_allclose(b[k], a[k], rtol=1e-10, atol=1e-12)
    # the fluctuations did move the grains: across the layer of release, and not together
    assert np.std(one[-1]["vz"]) > 0.5


@pytest.mark.parametrize("hold", [1, 2])
def test_fluctuations_continue_through_a_restart(tmp_path, hold):
    """Two runs of 150 steps with a restart file between them against the same two runs in one
    LIGGGHTS process: the per-grain states are in the restart file (LIGGGHTS's per-atom
    property, restored when the fix is defined again), the draws' index is the step (kept by
    the restart), and a state already at the step of the restart is not advanced again at the
    setup, so the two give the same grains bit for bit.  Against one unbroken run of 300 steps
    both differ by the drag a setup recomputes at the full-step velocity (LIGGGHTS's velocity
    Verlet evaluates forces at the half step, a setup at the full step: one step's drag off by
    dt/(2 t_d) = 9%; the same without fluctuations): measured 1.8e-5 of the heights' spread."""
    whole = _tracers(tmp_path / "whole", side=14, steps=300, every=150, hold=hold)
    continued = _tracers(tmp_path / "continued", side=14, steps=150, every=150, hold=hold, repeat=2)
    _tracers(tmp_path / "first", side=14, steps=150, every=150, hold=hold)
    second = _tracers(tmp_path / "second", side=14, steps=150, every=150, hold=hold, restarted=1,
                      restart_in=str(tmp_path / "first" / "tracers.restart"))
    assert whole[-1]["step"] == continued[-1]["step"] == second[-1]["step"] == 300
    assert "Resetting per-atom state of Fix rans_column_fluct_fluid" in (tmp_path / "second" / "log.tracers").read_text()
    for k in ("id", "z", "vx", "vy", "vz"):
        np.testing.assert_array_equal(second[-1][k], continued[-1][k])
    spread = np.std(whole[-1]["z"] - whole[0]["z"])
    assert np.max(np.abs(continued[-1]["z"] - whole[-1]["z"])) < 1e-4 * spread
    assert spread > 1.0


# ---------------------------------------------------------------------------
# the momentum budget with fluctuations

TINY = Scene.from_dict({"density_ratio": 2.0, "shields": 0.3, "length": 12.0, "bed_depth": 6.0, "column_depth": 4.0})
BUDGET = [f"f_fluid[{k}]" for k in range(1, 10)]


@pytest.fixture(scope="module")
def tiny_bed(tmp_path_factory):
    return prepare_bed(TINY, cache=tmp_path_factory.mktemp("cache"))


def _frozen(where, bed, **values):
    where.mkdir()
    vals = {"restart_in": str(bed.restart), "zlo": bed.surface - TINY.numerics.column_depth, "zhi": TINY.box_height,
            "profile_every": 1000, "pairs": 0, **values}
    decks.write_deck(where / "static_bed.in", "static_bed.in", vals)
    engine.run_deck("static_bed.in", where, log_name="log.static_bed")
    steps, cols = rawio.read_ave_time_columns(where / "static_bed_budget.txt", BUDGET)
    _, allfx = rawio.read_ave_time_columns(where / "static_bed_allfx.txt", ["c_allfx"])
    return steps, cols, allfx["c_allfx"]


def test_the_fluctuating_drag_is_what_the_grains_receive_and_what_the_fluid_loses(tmp_path, tiny_bed):
    """The bed at rest, pairs excluded, so the x force summed over every atom by LIGGGHTS
    (compute reduce) is the fluid's alone, every step for 2000 steps, at u_* = 1 (the grains
    at the surface in turbulence, the fluctuating drag changing by 0.6% of the total from step
    to step).  Grain side: that sum is, at every step, the fix's own sum of what it applied
    (vector 1 + 2), fluctuations included, to round-off.  Fluid side: the column takes its
    samples of those same forces; over the last 1500 steps the mean of what the fluid loses by
    its own profile (vector 5) is the mean the grains received to 2e-3 (the forces change at
    every step, the column at every solve: measured 4.4e-4), and its profile is not that of the
    same bed without fluctuations (u 7% higher at the surface, where the grains' volume
    fraction is 0.26): at rest, the grains' drag at the mean flow would have given it bit for
    bit."""
    common = {"steps": 2000, "update": 10, "sample": 10, "hold": 1, "budget_every": 1, "ustar": 1.0}
    steps, cols, allfx = _frozen(tmp_path / "on", tiny_bed, **common, fluid_extra=["fluctuations", "on", "3"])
    received = cols["f_fluid[1]"] + cols["f_fluid[2]"]
    assert len(allfx) == len(steps) == 2001  # steps 0 to 2000
    np.testing.assert_allclose(allfx, received, rtol=1e-10, atol=0.0)
    loss = cols["f_fluid[5]"]
    np.testing.assert_allclose(cols["f_fluid[3]"] + cols["f_fluid[4]"] + cols["f_fluid[8]"], loss, rtol=1e-9)
    late = steps > 500  # after the drag linearisation's first iterations
    assert loss[late].mean() == pytest.approx(received[late].mean(), rel=2e-3)
    assert np.std(np.diff(received[late])) > 1e-3 * abs(received[late].mean())
    _frozen(tmp_path / "off", tiny_bed, **common)
    _, _, on = rawio.read_fluid_profiles(tmp_path / "on" / "static_bed_profile.txt")
    _, _, off = rawio.read_fluid_profiles(tmp_path / "off" / "static_bed_profile.txt")
    surface = np.searchsorted(on["z"][-1], on["z"][-1][0] + 4.0)
    assert 0.1 < on["phi"][-1][surface] < 0.4
    assert abs(on["u"][-1][surface] / off["u"][-1][surface] - 1) > 0.02


#: a bed-load segment of static_bed.in (tests/test_fix_rans_column.py's MOVING): the tiny bed
#: sheared with contacts and time integration, the grains hopping
MOVING = {"integrate": 1, "buoyancy": "off", "gravity": 0.5, "ustar": 1.0, "steps": 2700, "update": 90,
          "budget_every": 30, "profile_every": 90, "pairs": 1}


@pytest.mark.parametrize("schedule", [{"hold": 1}, {"hold": 10, "sample": 30}], ids=["every-step", "offset"])
def test_the_fix_shortcuts_change_no_number_with_fluctuations(tmp_path, tiny_bed, schedule):
    """With fluctuations on (sigma_y 0: the tiny bed is planar), a bed-load segment on 2 ranks
    gives the same fluid profiles, budget, x force on all atoms and restart file (positions,
    velocities and the per-grain states), bit for bit, with ``shortcuts off`` (every sample in a
    pass of its own, which brings each grain's state to the step as the force pass would): at
    every step, and with the force held and the samples offset.  The fluctuations moved the
    grains: the restart file is not that of the same segment without them."""
    files = ("static_bed_profile.txt", "static_bed_budget.txt", "static_bed_allfx.txt", "static_bed.restart")
    out = {}
    for label, shortcuts, extra in (("on", "on", ["fluctuations", "on", "3", "sigma_y", "0"]),
                                    ("off", "off", ["fluctuations", "on", "3", "sigma_y", "0"]),
                                    ("none", "on", [])):
        where = tmp_path / label
        where.mkdir()
        vals = {"restart_in": str(tiny_bed.restart), "zlo": tiny_bed.surface - TINY.numerics.column_depth,
                "zhi": TINY.box_height, **MOVING, **schedule, "shortcuts": shortcuts, "fluid_extra": extra}
        decks.write_deck(where / "static_bed.in", "static_bed.in", vals)
        engine.run_deck("static_bed.in", where, nprocs=2, log_name="log.static_bed")
        out[label] = {f: (where / f).read_bytes() for f in files}
    for f in files:
        assert out["on"][f] == out["off"][f], f
    assert out["on"]["static_bed.restart"] != out["none"]["static_bed.restart"]


# ---------------------------------------------------------------------------
# a scene with fluctuations, end to end

def test_a_planar_transport_scene_with_fluctuations_runs_and_keeps_its_grains(tmp_path):
    """Scene.fluctuations through the deck (fluctuations on SEED sigma_y 0 in the default
    planar box) to a transport run of two segments, the second restarted from the first: every
    segment keeps every grain (a spanwise fluctuation would push them out through the y walls),
    and the per-grain states are restored at the restart."""
    from sedtrans.run import run_scene
    from sedtrans.scene import RunControl
    scene = TINY.replace(seed=4, fluctuations=True, fluctuation_seed=11)
    control = RunControl(max_time=4.0, average_time=2.0, min_transient=1.0, segment_time=2.0, block_time=0.5,
                         snapshot_interval=1.0, profile_interval=0.5, min_average_time=0.0)
    run_scene(scene, control, tmp_path / "run", progress=False, cache=tmp_path / "cache")
    logs = sorted((tmp_path / "run" / "segments").glob("*/log.liggghts"))
    assert len(logs) == 2
    for log in logs:
        text = log.read_text()
        assert "fluctuations on 11 sigma_y 0" in text
        atoms = [int(n) for n in re.findall(r"Loop time of \S+ on \d+ procs for \d+ steps with (\d+) atoms", text)]
        assert atoms and len(set(atoms)) == 1
    assert "Resetting per-atom state of Fix rans_column_fluct_fluid" in logs[1].read_text()


@pytest.mark.parametrize("lid", [None, 305.0])
def test_lid_reflects_the_grains_elastically(tmp_path, lid):
    """fix rans/column's ``lid Z``: nine grains of s = 1e12 (their drag, 18/s per unit slip and
    time, moves them by ~1e-9 in the run: ballistic) leave z0 = 300 at (u, w) = (u(z0), 1).
    With a lid at 305 each is mirrored at t = 5 and comes back down: at t = 10 it is at
    z = 2 x 305 - 310 = 300 with w = -1, its u unchanged (the lid takes no horizontal
    momentum), and no dumped centre was ever above the lid; the fix counts the 9 reflections.
    Without it (the negative control) the grains are at 310, still rising."""
    where = tmp_path / "lid"
    where.mkdir()
    col, _, _ = _wall_profile()
    u0 = float(col.velocity(Z0))
    vals = {**WALL, "z0": Z0, "u0": u0, "w0": 1.0, "s": 1e12, "seed": SEED, "side": 3, "steps": 1000,
            "every": 100, "lid": ["lid", lid] if lid is not None else []}
    decks.write_deck(where / "tracers.in", "tracers.in", vals)
    engine.run_deck("tracers.in", where, log_name="log.tracers")
    snaps = list(rawio.iter_dump(where / "tracers.dump"))
    last = snaps[-1]
    assert last["step"] == 1000 and len(last["z"]) == 9
    log = (where / "log.tracers").read_text()
    if lid is None:
        np.testing.assert_allclose(last["z"], Z0 + 10.0, atol=1e-6)
        np.testing.assert_allclose(last["vz"], 1.0, atol=1e-6)
        assert "lid at" not in log
        return
    assert max(float(np.max(s["z"])) for s in snaps) <= lid
    np.testing.assert_allclose(last["z"], 2.0 * lid - (Z0 + 10.0), atol=1e-6)
    np.testing.assert_allclose(last["vz"], -1.0, atol=1e-6)
    np.testing.assert_allclose(last["vx"], u0, rtol=1e-9)
    np.testing.assert_allclose(last["vy"], 0.0, atol=1e-6)
    assert "fix rans/column: lid at z = 305: 9 reflection(s) since the fix was created" in log


def test_lid_mirrors_the_fluctuation_the_grain_sees(tmp_path):
    """Light grains (s = 1, t_d = T_L/1300) released at z+ = 300 under a lid at 330 (sigma_z t
    reaches 30 by t = 25).  Draw for draw, a grain and its tracer part at the lid (one is
    mirrored, the other, a lag ~0.04 lower, turns back untouched and keeps its state), so the
    check is statistical: from t = 25 to 50 the fraction of grains within 5 of the lid is the
    model's own with the lid's rule (tracers mirrored with their w': measured 0.069-0.074
    against 0.069-0.072) within 4 binomial errors of 2025 grains (0.0057 at 0.07), and it is
    not the pile-up of tracers mirrored without their w' (0.21-0.33: a grain just reflected
    rides the same updraught back to the lid for T_L ~ 80).  No dumped centre is above the lid."""
    lid, near = 330.0, 5.0
    col, prof, fp = _wall_profile()
    snaps = _tracers(tmp_path / "lid", side=45, steps=5000, hold=1, sample=10, lid=["lid", lid])
    tags = snaps[0]["id"].astype(np.uint64)
    assert max(float(np.max(s["z"])) for s in snaps) <= lid
    walk = _model_walk(fp, snaps[0]["z"], tags, 5000, 0.01, 1, 100, lid=lid)
    plain = _model_walk(fp, snaps[0]["z"], tags, 5000, 0.01, 1, 100, lid=lid, mirror=False)
    n = len(tags)
    for snap in (s for s in snaps if s["step"] >= 2500):
        ours, model, unmirrored = (float(np.mean(z > lid - near)) for z in
                                   (snap["z"], walk[snap["step"]], plain[snap["step"]]))
        err = math.sqrt(model * (1.0 - model) / n)
        assert model > 0.05 and abs(ours - model) < 4.0 * err, (snap["step"], ours, model)
        assert unmirrored - ours > 20.0 * err, (snap["step"], ours, unmirrored)
