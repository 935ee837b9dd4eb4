"""Shared fixtures: where the engine, the decks and the solver library are."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from sedtrans import engine

REPO = engine.repo_root()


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
