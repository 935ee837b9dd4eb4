"""tools/tsat.py: the saturation-time campaign's tables, on synthetic runs of known T_sat (the
runs themselves are the campaign's, not a test's)."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

import tsat
from sedtrans import saturation, units
from sedtrans.scene import Scene

DT = 0.189  # one record per fluid solve at the defaults (90 steps x 0.0021)


def fake_run(name: str, seed: int, t_sat: float, rng) -> SimpleNamespace:
    """A result whose flux relaxes with ``t_sat`` after every step of the case's schedule, and
    whose u_* (vector 9) follows the schedule one solve late, with noise on q."""
    c = tsat.CASES[name]
    t = np.arange(0.0, c.duration + 1e-9, DT)
    steps = saturation.schedule_steps(c.forcing, c.high)
    q_of = {c.low: 0.2, c.high: 0.6}
    theta = np.full_like(t, c.high)
    q = np.full_like(t, q_of[c.high])
    for ts, before, after in steps:
        later = t >= ts
        theta[t >= ts + DT] = after
        q[later] = saturation.relaxation(t[later] - ts, q_of[before], q_of[after], t_sat)
    q = q + 0.02 * rng.normal(size=len(t))
    ustar = np.sqrt(theta * (c.density_ratio - 1.0))
    n_grains = np.where(theta == c.high, 20.0, 10.0)    # sum_u = n A u, sum_u2 = n A u^2 (Eqs. 32-33)
    scene = Scene(density_ratio=c.density_ratio, shields=c.high, length=c.length, seed=seed).to_dict()
    height = Scene(density_ratio=c.density_ratio, shields=c.high).box_height - 10.0
    return SimpleNamespace(profiles={"z": np.linspace(-4.0, height, 50)}, timeseries={"t": t, "q": q, "shear_velocity": ustar, "sum_u": n_grains * 2.0,
                                       "sum_u2": n_grains * 4.0},
                           attrs={"area": 100.0, "z_reference": 10.0, "git_commit": "abc1234", "created": "now"},
                           scene=scene)


def test_blocks_align_on_the_step():
    x = np.arange(7.0)
    assert tsat._blocked(x, 2, from_end=True).tolist() == [1.5, 3.5, 5.5]
    assert tsat._blocked(x, 2, from_end=False).tolist() == [0.5, 2.5, 4.5]


def test_every_case_runs_its_whole_schedule():
    for name, c in tsat.CASES.items():
        args = tsat.run_args(name, 1, tsat.Path("/tmp/x"))
        assert args[args.index("--max-time") + 1] == f"{c.duration:g}"
        assert float(args[args.index("--min-transient") + 1]) + float(args[args.index("--min-average-time") + 1]) \
            == pytest.approx(c.duration)
        steps = saturation.schedule_steps(c.forcing, c.high)
        assert len(steps) == (1 if c.down_only else 2 * c.cycles)
        assert steps[-1][0] + c.half_period == pytest.approx(c.duration) and steps[0][0] == c.start


@pytest.mark.parametrize("name", ["water-steady", "air-inertia", "water-inertia-down"])
def test_collect_and_fit_recover_a_known_saturation_time(name, tmp_path, monkeypatch):
    """Every step is cut out and fitted, except an inertia case's first, from the start."""
    c = tsat.CASES[name]
    t_sat = 0.08 * c.half_period
    rng = np.random.default_rng(7)
    runs, segs = [], []
    for seed in c.seeds:
        row, rows = tsat.step_rows(name, fake_run(name, seed, t_sat, rng))
        runs.append(row)
        segs += rows
    assert all(r["schedule_max_rel_dev"] < 1e-12 for r in runs)
    assert runs[0]["q_low"] == pytest.approx(0.2, abs=0.01) and runs[0]["n_high"] == pytest.approx(0.2)
    assert runs[0]["u_bar_high"] == pytest.approx(2.0)
    used = 1 if c.down_only else 2 * c.cycles - (1 if c.inertia else 0)
    assert len(segs) == used * len(c.seeds)
    directions = ["down"] if c.down_only else (["up"] if c.inertia else ["up", "down"])
    tsat.write_csv(tmp_path / "runs.csv", runs, "test")
    tsat.write_csv(tmp_path / "segments.csv", segs, "test")
    monkeypatch.setattr(tsat, "CASES", {name: c})
    out = {r["direction"]: r for r in tsat.fit(tmp_path)}
    assert sorted(out) == sorted(directions)
    for direction in directions:
        r = out[direction]
        assert r["repetitions"] == (1 if c.down_only else c.cycles) * len(c.seeds)
        # the block's lag is its centre: a bias of at most half a record, and the blocks of the
        # long cases (up to 6 sqrt(d/g)) average a curved exponential: about 1% of T_sat
        assert abs(r["t_sat"] - t_sat) < max(3 * r["t_sat_err"], 0.5 * DT, 0.015 * t_sat), r
        assert r["h_over_ustar"] == pytest.approx((Scene(density_ratio=c.density_ratio, shields=c.high).box_height - 10.0)
                                             / units.shear_velocity(c.density_ratio, r["shields_to"]))
    assert (tmp_path / "summary.csv").read_text().startswith("# tools/tsat.py")
    assert math.isfinite(out[directions[0]]["eq51_eq36"])
