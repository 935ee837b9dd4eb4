"""Readers of the raw files LIGGGHTS and ``fix rans/column`` write.

Every reader tolerates a truncated last record (a run killed mid-write): it
returns the complete records and drops the partial one.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["RawFileError", "load_dump", "iter_dump", "iter_binary_dump", "read_ave_time", "read_ave_time_columns",
           "read_ave_spatial", "ThermoReader", "read_fluid_profiles"]


class RawFileError(RuntimeError):
    pass


def _records(path: Path):
    """Split a LIGGGHTS text dump into its snapshots: (step, column names, rows as text)."""
    lines = Path(path).read_text().splitlines()
    i = 0
    while i < len(lines):
        if lines[i] != "ITEM: TIMESTEP":
            raise RawFileError(f"{path}: line {i + 1} should start a snapshot ('ITEM: TIMESTEP')")
        try:
            step = int(lines[i + 1])
            n = int(lines[i + 3])
            names = lines[i + 8].split()[2:]
        except (IndexError, ValueError):
            return  # truncated header
        rows = lines[i + 9:i + 9 + n]
        if len(rows) < n or any(len(r.split()) != len(names) for r in rows[-1:]):
            return  # truncated snapshot
        yield step, names, rows
        i += 9 + n


def iter_dump(path: Path):
    """Snapshots of a text dump as dicts of arrays (plus ``step``)."""
    for step, names, rows in _records(path):
        data = np.loadtxt(rows, ndmin=2) if rows else np.empty((0, len(names)))
        out = {name: data[:, j] for j, name in enumerate(names)}
        out["step"] = step
        yield out


def load_dump(path: Path) -> dict:
    """The first snapshot of a text dump."""
    for snap in iter_dump(path):
        return snap
    raise RawFileError(f"{path} holds no complete snapshot")


def iter_binary_dump(path: Path, names):
    """Snapshots of a LIGGGHTS binary ``dump custom`` (a file name ending in ``.bin``) as
    dicts of arrays (plus ``step``), its columns named ``names`` (the dump's fields, which
    the file does not hold).  Per snapshot (LIGGGHTS 3.8, ``DumpCustom::header_binary``
    and ``write_binary``, in the writer's native byte order, read here as little-endian:
    x86): the step and the atom count (int64), the
    triclinic flag (int32), the six boundary flags (int32), the box bounds (6 float64, 9
    if triclinic), the values per atom and the number of chunks (int32), then per chunk
    its value count (int32) and the values (float64), atom after atom."""
    raw = Path(path).read_bytes()
    names = list(names)
    head = np.dtype([("step", "<i8"), ("natoms", "<i8"), ("triclinic", "<i4"), ("boundary", "<i4", 6)])
    at = 0

    def take(dtype, count):
        """The next ``count`` values, or None where the file ends first (a truncated snapshot)."""
        nonlocal at
        size = np.dtype(dtype).itemsize * count
        if at + size > len(raw):
            return None
        out = np.frombuffer(raw, dtype, count, at)
        at += size
        return out

    while at < len(raw):
        start = at
        h = take(head, 1)
        if h is None:
            return
        h = h[0]
        if h["triclinic"] not in (0, 1) or h["natoms"] < 0:
            raise RawFileError(f"{path}: byte {start} does not start a snapshot of a binary dump")
        box, sizes = take("<f8", 9 if h["triclinic"] else 6), take("<i4", 2)
        if box is None or sizes is None:
            return
        size_one, nchunk = (int(v) for v in sizes)
        if size_one != len(names):
            raise RawFileError(f"{path}: snapshot of step {int(h['step'])} has {size_one} values per atom, "
                               f"not the {len(names)} of its fields {names}")
        chunks = []
        for _ in range(nchunk):
            n = take("<i4", 1)
            values = take("<f8", int(n[0])) if n is not None else None
            if values is None:
                return
            chunks.append(values)
        data = np.concatenate(chunks) if chunks else np.empty(0)
        if data.size != int(h["natoms"]) * len(names):
            raise RawFileError(f"{path}: snapshot of step {int(h['step'])} holds {data.size} values, "
                               f"not {int(h['natoms'])} atoms x {len(names)}")
        data = data.reshape(-1, len(names))
        out = {name: data[:, j].copy() for j, name in enumerate(names)}
        out["step"] = int(h["step"])
        yield out


def read_ave_time(path: Path):
    """A ``fix ave/time`` file: (steps, values[n, ncols])."""
    rows = []
    for line in Path(path).read_text().splitlines():
        if not line or line.startswith("#"):
            continue
        rows.append(line.split())
    if rows and len(rows[-1]) != len(rows[0]):
        rows.pop()
    if not rows:
        return np.empty(0, int), np.empty((0, 0))
    a = np.array(rows, dtype=float)
    return a[:, 0].astype(np.int64), a[:, 1:]


def read_ave_time_columns(path: Path, names=None):
    """A ``fix ave/time`` file read by column name (its ``# TimeStep ...`` header).

    Parameters
    ----------
    names : iterable of str, optional
        Columns that must be present (e.g. ``c_sums[1]``); a missing one raises
        :class:`RawFileError` naming it.

    Returns
    -------
    steps : ndarray (n,)
    columns : dict name -> ndarray (n,), every column of the file
    """
    path = Path(path)
    header = None
    for line in path.read_text().splitlines():
        if line.startswith("# TimeStep"):
            header = line.split()[2:]
            break
    if header is None:
        raise RawFileError(f"{path}: no '# TimeStep ...' header line (not a fix ave/time file?)")
    missing = [n for n in (names or ()) if n not in header]
    if missing:
        raise RawFileError(f"{path}: no column {missing[0]} (the file has: {' '.join(header)})")
    steps, values = read_ave_time(path)
    if values.size and values.shape[1] != len(header):
        raise RawFileError(f"{path}: {values.shape[1]} values per row, header names {len(header)}")
    values = values.reshape(len(steps), len(header))
    return steps, {name: values[:, j] for j, name in enumerate(header)}


def read_ave_spatial(path: Path, names=None):
    """A ``fix ave/spatial`` file (1d bins), read by column name (its ``# Bin Coord ...`` header).

    Parameters
    ----------
    names : iterable of str, optional
        Value columns that must be present (e.g. ``c_grain[2]``); a missing one raises
        :class:`RawFileError` naming it.

    Returns
    -------
    steps : ndarray (nout,)
    coord : ndarray (nbins,)
        Bin centres.
    values : dict name -> ndarray (nout, nbins), ``Ncount`` and every value column.
    """
    path = Path(path)
    text = path.read_text().splitlines()
    header = next((ln.split()[1:] for ln in text if ln.startswith("# Bin ") or ln.startswith("# Chunk ")), None)
    if header is None or len(header) < 3 or header[1] not in ("Coord", "Coord1"):
        raise RawFileError(f"{path}: no '# Bin Coord Ncount ...' header (not a 1d fix ave/spatial file?)")
    columns = header[2:]
    missing = [n for n in (names or ()) if n not in columns]
    if missing:
        raise RawFileError(f"{path}: no column {missing[0]} (the file has: {' '.join(columns)})")
    lines = [ln for ln in text if ln and not ln.startswith("#")]
    steps, blocks, coord = [], [], None
    i = 0
    while i < len(lines):
        head = lines[i].split()
        if len(head) != 2:
            raise RawFileError(f"{path}: expected 'step nbins', got {lines[i]!r}")
        step, nbins = int(head[0]), int(head[1])
        rows = lines[i + 1:i + 1 + nbins]
        if len(rows) < nbins or (rows and len(rows[-1].split()) != len(rows[0].split())):
            break
        a = np.array([r.split() for r in rows], dtype=float)
        if a.shape[1] != 2 + len(columns):
            raise RawFileError(f"{path}: {a.shape[1] - 2} values per bin, the header names {len(columns)}")
        if coord is None:
            coord = a[:, 1]
        steps.append(step)
        blocks.append(a[:, 2:])
        i += 1 + nbins
    if not blocks:
        return np.empty(0, int), np.empty(0), {c: np.empty((0, 0)) for c in columns}
    stacked = np.stack(blocks)
    return np.array(steps, dtype=np.int64), coord, {c: stacked[:, :, j] for j, c in enumerate(columns)}


class ThermoReader:
    """Thermo lines of a running LIGGGHTS, by column name: feed it every printed line;
    after the ``Step ...`` header it returns a dict for each row of numbers (else None)."""

    def __init__(self):
        self.names = None

    def __call__(self, line: str):
        words = line.split()
        if words and words[0] == "Step":
            self.names = words
            return None
        if self.names is None or len(words) != len(self.names):
            return None
        try:
            values = [float(w) for w in words]
        except ValueError:
            return None
        return dict(zip(self.names, values))


def read_fluid_profiles(path: Path):
    """The ``output`` file of ``fix rans/column``.

    Returns
    -------
    steps : ndarray (nout,)
    times : ndarray (nout,)
    table : dict of ndarray (nout, nnodes) for z, u, ell, tau_f, tau_p, phi, fx
    """
    path = Path(path)
    lines = path.read_text().splitlines()
    header = lines[0].split() if lines else []
    if header[:3] != ["step", "time", "z"]:
        raise RawFileError(f"{path}: not a fix rans/column profile file (header {header!r})")
    rows = [ln.split() for ln in lines[1:] if ln.strip()]
    if rows and len(rows[-1]) != len(header):
        rows.pop()  # truncated last line
    if not rows:
        return np.empty(0, np.int64), np.empty(0), {k: np.empty((0, 0)) for k in header[2:]}
    a = np.array(rows, dtype=float)
    steps = a[:, 0].astype(np.int64)
    uniq, counts = np.unique(steps, return_counts=True)
    nn = counts.max()
    keep = uniq[counts == nn]  # a profile cut short by a kill is dropped
    a = np.concatenate([a[steps == s] for s in keep]).reshape(len(keep), nn, a.shape[1])
    table = {name: a[:, :, j + 2] for j, name in enumerate(header[2:])}
    return keep, a[:, 0, 1], table
