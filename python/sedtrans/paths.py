"""Where the repository's parts are: the one place that knows the checkout's layout.

sedtrans is installed editable from its repository (``make`` does this), so the
decks, the engine and the solver library are found relative to this file.
``$SEDTRANS_LIGGGHTS`` and ``$SEDTRANS_LIBRANS`` point elsewhere when set (tests
use them to inject a failing engine); ``$SEDTRANS_CACHE`` moves the user cache.
"""
from __future__ import annotations

import os
from pathlib import Path

__all__ = ["repo_root", "inputs_dir", "build_dir", "archive_dir", "liggghts_binary", "solver_library", "solver_sources",
           "cache_dir"]


def repo_root() -> Path:
    """The repository checkout this package is installed from (editable install)."""
    return Path(__file__).resolve().parents[2]


def inputs_dir() -> Path:
    """The deck templates (``inputs/``)."""
    return repo_root() / "inputs"


def build_dir() -> Path:
    """Build outputs (``build/``)."""
    return repo_root() / "build"


def archive_dir(campaign: str) -> Path:
    """The committed archive of a reproduction campaign (``reproduce/store/<campaign>``,
    :mod:`sedtrans.archive`)."""
    return repo_root() / "reproduce" / "store" / campaign


def liggghts_binary() -> Path:
    """The engine: ``$SEDTRANS_LIGGGHTS`` or ``build/liggghts``."""
    env = os.environ.get("SEDTRANS_LIGGGHTS")
    return Path(env) if env else build_dir() / "liggghts"


def solver_library() -> Path:
    """The column solver's C API: ``$SEDTRANS_LIBRANS`` or ``build/librans_column.so``."""
    env = os.environ.get("SEDTRANS_LIBRANS")
    return Path(env) if env else build_dir() / "librans_column.so"


def solver_sources() -> tuple[Path, ...]:
    """The sources of the solver library: every ``fix_rans_column/rans_column_*.{cpp,h}`` (the
    pure solver and its C API; the Makefile builds ``build/librans_column.so`` from the same
    pattern).  The fix's LIGGGHTS-side files are named otherwise."""
    fix = repo_root() / "fix_rans_column"
    return tuple(sorted([*fix.glob("rans_column_*.cpp"), *fix.glob("rans_column_*.h")]))


def cache_dir() -> Path:
    """The user cache (settled beds, a solver library compiled without a build):
    ``$SEDTRANS_CACHE`` or ``~/.cache/sedtrans``."""
    env = os.environ.get("SEDTRANS_CACHE")
    return (Path(env) if env else Path.home() / ".cache" / "sedtrans").resolve()
