"""Shared fixtures: where the engine, the decks and the solver library are."""
from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

from sedtrans import engine
from sedtrans.scene import RunControl, Scene

REPO = engine.repo_root()
# the campaign tools (tools/bench.py, peer.py, stress.py) are scripts, not part of the package
sys.path.insert(0, str(REPO / "tools"))


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: a physics check that takes more than a few seconds")


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def liggghts() -> Path:
    return engine.liggghts_path()


@pytest.fixture
def deck_dir(tmp_path, repo):
    """A scratch run directory holding a copy of inputs/."""
    shutil.copytree(repo / "inputs", tmp_path / "inputs")
    return tmp_path


#: A tiny bed-load scene (12 d box, ~100 grains) and a short run control: a run takes seconds.
#: Seed 4: a 12 d box has a dozen surface grains.  At the default t_c/15 the seed-1 bed armours
#: within 4 sqrt(d/g) at Theta = 0.3 and stays locked when continued at t_c/25 or t_c/50 too;
#: the seed-2 flux still rises at t = 14; seeds 3-5 are steady from t ~ 5 (q_sat 0.32, 0.35, 0.20).
TINY = Scene.from_dict({"density_ratio": 2.0, "shields": 0.3, "length": 12.0, "bed_depth": 6.0, "column_depth": 4.0,
                        "seed": 4})
QUICK = RunControl(max_time=14.0, average_time=6.0, min_transient=2.0, segment_time=4.0, block_time=0.5,
                   snapshot_interval=1.0, profile_interval=0.5, min_average_time=0.0)


@pytest.fixture(scope="session")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("bedcache")


@pytest.fixture(scope="session")
def tiny_result(tmp_path_factory, cache):
    """result.h5 of the tiny scene, run once per session."""
    from sedtrans.run import run_scene
    out = tmp_path_factory.mktemp("tiny")
    return run_scene(TINY, QUICK, out, progress=False, cache=cache)
