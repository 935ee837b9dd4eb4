"""The readers of the raw files: the binary snapshot dump."""
from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import TINY
from sedtrans import rawio, records

NAMES = ("id", "radius", "x")


def _snapshot(step, chunks, triclinic=0):
    """One snapshot of a LIGGGHTS binary dump, laid out as DumpCustom::header_binary and
    write_binary write it (little-endian)."""
    natoms = sum(len(c) for c in chunks) // len(NAMES)
    out = np.array([step, natoms], "<i8").tobytes() + np.array([triclinic, 1, 1, 0, 0, 0, 2], "<i4").tobytes()
    out += np.arange(9 if triclinic else 6, dtype="<f8").tobytes()
    out += np.array([len(NAMES), len(chunks)], "<i4").tobytes()
    for c in chunks:
        out += np.array([len(c)], "<i4").tobytes() + np.asarray(c, "<f8").tobytes()
    return out


def test_a_binary_dump_gives_every_snapshot_and_drops_a_truncated_last_one(tmp_path):
    """Two snapshots, the second from two ranks (two chunks) and triclinic: every value
    comes back in its column.  Cut anywhere inside the second snapshot, the file gives
    the first one only (a run killed mid-write)."""
    first = _snapshot(100, [[1, 0.5, 3.25, 2, 0.45, -1.0]])
    second = _snapshot(200, [[1, 0.5, 3.5], [2, 0.45, 7.0, 3, 0.55, 1e-300]], triclinic=1)
    path = tmp_path / "snap.bin"
    path.write_bytes(first + second)
    snaps = list(rawio.iter_binary_dump(path, NAMES))
    assert [s["step"] for s in snaps] == [100, 200]
    np.testing.assert_array_equal(snaps[0]["x"], [3.25, -1.0])
    np.testing.assert_array_equal(snaps[1]["id"], [1, 2, 3])
    np.testing.assert_array_equal(snaps[1]["radius"], [0.5, 0.45, 0.55])
    np.testing.assert_array_equal(snaps[1]["x"], [3.5, 7.0, 1e-300])
    for cut in range(len(first), len(first) + len(second)):
        path.write_bytes((first + second)[:cut])
        assert [s["step"] for s in rawio.iter_binary_dump(path, NAMES)] == [100]


def test_a_binary_dump_of_other_fields_is_refused_naming_them(tmp_path):
    path = tmp_path / "snap.bin"
    path.write_bytes(_snapshot(100, [[1, 0.5, 3.25]]))
    with pytest.raises(rawio.RawFileError, match=r"3 values per atom, not the 2 of its fields \['id', 'x'\]"):
        list(rawio.iter_binary_dump(path, ("id", "x")))


@pytest.fixture(scope="module")
def tiny_bed(cache):
    from sedtrans.bed import prepare_bed
    return prepare_bed(TINY, cache=cache)


def test_the_snapshots_of_a_segment_agree_with_its_time_series(tmp_path, tiny_bed):
    """A tiny transport segment on 2 ranks (two chunks per snapshot): the binary
    snapshots hold every mobile grain once, in id order, and at each of their steps the
    sums the time series records by another path (compute reduce over compute
    transport/grain) are those of the snapshot's grains: V u (Eq. 29) to round-off, the
    dump being exact."""
    from sedtrans import decks, engine
    from sedtrans.deckvalues import transport_values
    from sedtrans.run import intervals
    from sedtrans.scene import RunControl
    iv = intervals(TINY, RunControl())
    vals = transport_values(TINY, tiny_bed, iv, tiny_bed.restart, 4 * iv.timeseries)
    vals.update(snap_every=iv.timeseries)
    decks.write_deck(tmp_path / "transport.in", "transport.in", vals)
    engine.run_deck("transport.in", tmp_path, nprocs=2, log_name="log.transport")
    snaps = list(rawio.iter_binary_dump(tmp_path / "seg_snapshots.bin", records.SNAPSHOT))
    steps, cols = rawio.read_ave_time_columns(tmp_path / "seg_timeseries.txt", ["c_sums[1]", "c_sums[6]"])
    assert len(snaps) >= 4 and [s["step"] for s in snaps[-4:]] == list(steps[-4:])
    for s, flux, volume in zip(snaps[-4:], cols["c_sums[1]"][-4:], cols["c_sums[6]"][-4:]):
        ids = s["id"].astype(np.int64)
        assert len(ids) == len(set(ids)) and np.all(np.diff(ids) > 0)
        v = 4.0 / 3.0 * math.pi * s["radius"] ** 3
        assert np.sum(v) == pytest.approx(volume, rel=1e-12)
        assert np.sum(v * s["vx"]) == pytest.approx(flux, rel=1e-9)
        assert flux > 0.0
