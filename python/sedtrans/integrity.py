"""Files checked on open and written without ever leaving a corrupt store (issue 11).

Every file sedtrans reads back (``result.h5``, ``sweep.h5``, a run's ``state.json`` and
``scene.json``, a segment's ``data.npz``, a LIGGGHTS restart) is opened here first: a
truncated, corrupt or foreign file raises :class:`CorruptFileError` naming the file and
what is wrong with it, and is never read as data.  A write that fails (disk full,
read-only or unwritable directory) raises :class:`OutputWriteError` naming the file and
the system's reason; the writers write under a temporary name and rename, so the file
under the final name is the old one or the new one, never a part of either.
"""
from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import struct
import zipfile
import zlib
from pathlib import Path

import numpy as np

__all__ = ["CorruptFileError", "OutputWriteError", "read_json", "check_state", "load_npz", "open_h5",
           "reading", "check_result_file", "check_sweep_file", "check_restart", "file_digest", "writing",
           "RESULT_GROUPS", "COMPACT_GROUPS", "RESULT_ATTRS"]


class CorruptFileError(RuntimeError):
    """A file is truncated, corrupt or not the kind expected; the message names it."""

    def __init__(self, path, what: str):
        super().__init__(f"{path}: {what}")
        self.path = Path(path)


class OutputWriteError(RuntimeError):
    """Writing a file failed (disk full, read-only directory, ...); nothing was left half-written."""

    def __init__(self, path, exc: OSError):
        reason = os.strerror(exc.errno) if exc.errno else str(exc)
        hint = {errno.ENOSPC: " (the disk is full)", errno.EDQUOT: " (disk quota exceeded)",
                errno.EROFS: " (read-only file system)", errno.EACCES: " (no permission to write there)",
                errno.EPERM: " (not permitted: read-only or immutable directory)"}.get(exc.errno, "")
        super().__init__(f"cannot write {path}: {reason}{hint}; the file under that name, if any, is unchanged")
        self.path = Path(path)
        self.errno = exc.errno


@contextlib.contextmanager
def writing(path, tmp=None):
    """``with writing(final, tmp):`` turns an OSError of the block into
    :class:`OutputWriteError` naming ``final``, and removes ``tmp`` (the temporary file
    the block writes before renaming it to ``final``)."""
    try:
        yield
    except OSError as exc:
        if tmp is not None:
            with contextlib.suppress(OSError):
                Path(tmp).unlink(missing_ok=True)
        raise OutputWriteError(path, exc) from exc


# ---------------------------------------------------------------------------
# JSON

def read_json(path, what: str, required: tuple[str, ...] = ()):
    """Parse a JSON object file; a missing, unreadable, truncated or foreign file (not an
    object, or without the ``required`` keys) raises :class:`CorruptFileError`."""
    path = Path(path)
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise CorruptFileError(path, f"no such file (expected {what})") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise CorruptFileError(path, f"not a readable {what} (truncated or corrupt: {exc})") from None
    if not isinstance(data, dict):
        raise CorruptFileError(path, f"not a {what}: a JSON {type(data).__name__}, not an object")
    missing = [k for k in required if k not in data]
    if missing:
        raise CorruptFileError(path, f"not a {what}: no key {missing[0]!r}")
    return data


def check_state(path) -> dict:
    """A run's ``state.json``: ``segments``, a list of {index, step_start, step_end}
    (whole numbers, steps increasing), and ``origin``."""
    state = read_json(path, "sedtrans run state", ("segments",))
    segs = state["segments"]
    if not isinstance(segs, list):
        raise CorruptFileError(path, "not a sedtrans run state: 'segments' is not a list")
    end = None
    for i, s in enumerate(segs):
        ok = isinstance(s, dict) and all(isinstance(s.get(k), int) and not isinstance(s.get(k), bool)
                                         for k in ("index", "step_start", "step_end"))
        if not ok:
            raise CorruptFileError(path, f"segment entry {i} is not {{index, step_start, step_end}}: {s!r}")
        if s["step_end"] <= s["step_start"] or (end is not None and s["step_start"] != end):
            raise CorruptFileError(path, f"segment entry {i} has steps {s['step_start']}-{s['step_end']} "
                                         f"that do not follow the previous segment's end {end}")
        end = s["step_end"]
    if not isinstance(state.get("origin", 0), int):
        raise CorruptFileError(path, f"'origin' is not a whole number: {state.get('origin')!r}")
    return state


# ---------------------------------------------------------------------------
# numpy archives

def load_npz(path, required: tuple[str, ...] = ()) -> dict:
    """Every array of a ``.npz`` archive, read in full (so that a corrupt member is found
    now, by its CRC); a truncated, corrupt or foreign archive raises :class:`CorruptFileError`."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
    except FileNotFoundError:
        raise CorruptFileError(path, "no such file (expected the data of a completed segment)") from None
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        raise CorruptFileError(path, f"not a readable numpy archive (truncated or corrupt: {exc})") from None
    missing = [k for k in required if k not in data]
    if missing:
        raise CorruptFileError(path, f"not the data of a sedtrans segment: no array {missing[0]!r}")
    return data


# ---------------------------------------------------------------------------
# HDF5

_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def open_h5(path, what: str):
    """``h5py.File(path, "r")``, with a missing, truncated or non-HDF5 file raising
    :class:`CorruptFileError` naming it."""
    import h5py

    path = Path(path)
    if not path.exists():
        raise CorruptFileError(path, f"no such file (expected {what})")
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
    except OSError as exc:
        raise CorruptFileError(path, f"cannot be read ({exc})") from None
    if head != _HDF5_SIGNATURE:
        raise CorruptFileError(path, f"not an HDF5 file (expected {what})")
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        raise CorruptFileError(path, f"not a readable HDF5 file (truncated or corrupt: {exc})") from None


@contextlib.contextmanager
def reading(path):
    """``with reading(path):`` turns an error of the block, reading an opened file, into
    :class:`CorruptFileError` naming ``path`` (a damaged dataset, a missing member)."""
    try:
        yield
    except CorruptFileError:
        raise
    except (OSError, KeyError, ValueError, RuntimeError, TypeError) as exc:
        raise CorruptFileError(path, f"corrupt or foreign content ({type(exc).__name__}: {exc})") from None


#: What every result.h5 holds (sedtrans.results.write_result).
RESULT_GROUPS = ("summary", "profiles", "profiles/grains", "timeseries", "snapshots")
#: What a compact copy holds instead (sedtrans.results.write_compact: no time series and no
#: snapshots, the values computed from them in /derived); it carries the attribute ``compact``.
COMPACT_GROUPS = ("summary", "profiles", "profiles/grains", "derived")
RESULT_ATTRS = ("status", "sedtrans_version")


def check_result_file(f, path) -> None:
    """An open ``result.h5`` has the groups and attributes of :func:`sedtrans.results.write_result`
    (or, with the attribute ``compact``, of :func:`sedtrans.results.write_compact`)."""
    for g in COMPACT_GROUPS if "compact" in f.attrs else RESULT_GROUPS:
        if g not in f:
            raise CorruptFileError(path, f"not a sedtrans result file: no group /{g}")
    for a in RESULT_ATTRS:
        if a not in f.attrs:
            raise CorruptFileError(path, f"not a sedtrans result file: no attribute {a!r}")


def check_sweep_file(f, path) -> None:
    """An open ``sweep.h5`` lists its ``columns``, each a dataset of one length."""
    if "columns" not in f.attrs:
        raise CorruptFileError(path, "not a sedtrans sweep table: no attribute 'columns'")
    lengths = set()
    for name in f.attrs["columns"]:
        name = name.decode() if isinstance(name, bytes) else str(name)
        if name not in f:
            raise CorruptFileError(path, f"sweep table lists column {name!r} but has no dataset of it")
        lengths.add(f[name].shape[0] if f[name].shape else -1)
    if len(lengths) > 1:
        raise CorruptFileError(path, f"sweep table columns have different lengths {sorted(lengths)}")


# ---------------------------------------------------------------------------
# LIGGGHTS restart files

#: A LIGGGHTS 3.8 restart starts with the header flag VERSION (int 0), the length of the
#: version string (int) and the string "Version LIGGGHTS..." (write_restart.cpp, header()).
_RESTART_VERSION_FLAG = 0
_RESTART_MAGIC = b"Version LIGGGHTS"


def file_digest(path) -> dict:
    """Size and sha256 of a file (kept for a restart when its segment completes)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return {"size": Path(path).stat().st_size, "sha256": h.hexdigest()}


def check_restart(path, expected: dict | None = None) -> Path:
    """A LIGGGHTS restart file about to be read: it exists, starts with LIGGGHTS's header,
    and (when ``expected`` gives the size and sha256 recorded when it was written) is
    that file byte for byte.  Raises :class:`CorruptFileError` naming it otherwise."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(8 + 64)
    except FileNotFoundError:
        raise CorruptFileError(path, "no such restart file") from None
    except OSError as exc:
        raise CorruptFileError(path, f"restart file cannot be read ({exc})") from None
    if len(head) < 8 + len(_RESTART_MAGIC):
        raise CorruptFileError(path, f"restart file truncated ({len(head)} bytes)")
    flag, n = struct.unpack("<ii", head[:8])
    if flag != _RESTART_VERSION_FLAG or not 0 < n < 4096 or not head[8:].startswith(_RESTART_MAGIC):
        raise CorruptFileError(path, "not a LIGGGHTS restart file (no LIGGGHTS version header)")
    if expected:
        got = file_digest(path)
        if got["size"] != expected.get("size"):
            raise CorruptFileError(path, f"restart file is {got['size']} bytes, {expected.get('size')} were "
                                         "written (truncated or overwritten)")
        if "sha256" in expected and got["sha256"] != expected["sha256"]:
            raise CorruptFileError(path, "restart file differs from the one written (sha256 mismatch: corrupt)")
    return path
