"""The segment store of a run directory: identity, lock, completed segments, raw files -> arrays.

A run directory holds ``scene.json`` (what it is a run of), ``state.json`` (the
completed segments), ``segments/NNNN/`` (deck, LIGGGHTS log, processed data
``data.npz`` and the restart of the last completed segment) and, at the end,
``result.h5``.  A segment counts only once it is listed in ``state.json`` (its
``done.json`` written first); a run that is killed is taken up again from the
last completed segment, and nothing finished is lost.

``data.npz`` of a segment, and the concatenation :meth:`RunStore.load` returns,
hold arrays under these keys (names from :mod:`sedtrans.records`; steps counted from the
run's origin, see :meth:`RunStore.open_segments`):

- ``ts_steps`` and ``ts_<name>`` for every time-series and budget column;
- ``fl_steps`` and ``fl_<column>`` for the fluid profiles (``z``, ``u``, ``ell``,
  ``tau_f``, ``tau_p``, ``phi``, ``fx``: one row per record, one column per node);
- ``gp_steps``, ``gp_coord`` (bin centres), ``gp_bin`` (bin width), ``gp_count`` and
  ``gp_<name>`` for the grain profiles (per record and bin: the mean count over the
  samples and the per-grain means);
- ``sn_steps``, ``sn_id`` and ``sn_<field>`` for the snapshots (float32, one row per
  snapshot, one column per grain in ``sn_id`` order).
"""
from __future__ import annotations

import fcntl
import json
import os
import shutil
from pathlib import Path

import numpy as np

from . import identity, integrity, rawio, records

__all__ = ["StoreError", "RunStore", "process_segment", "atomic_json", "RAW_FILES"]

#: The raw files a transport segment writes (prefix ``seg_``), converted and deleted.
#: (The snapshots are a binary dump since 2026-12-20: writing them as text took ~0.4% of a
#: paper-size bed-load run, as much as the rest of the recording; a segment written before
#: that holds ``seg_snapshots.dump``, read the same.)
RAW_FILES = ("seg_timeseries.txt", "seg_budget.txt", "seg_fluid.txt", "seg_grains.txt", "seg_snapshots.bin",
             "seg_snapshots.dump")


class StoreError(RuntimeError):
    pass


def atomic_json(path: Path, data) -> None:
    """Write JSON under a temporary name and rename it: never a partial file."""
    tmp = path.with_name(path.name + ".tmp")
    with integrity.writing(path, tmp):  # disk full, read-only: a clear error, the old file kept
        tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
        os.replace(tmp, path)


def process_segment(seg: Path, bin_width: float) -> None:
    """Convert a finished segment's raw outputs into ``data.npz`` (keys in the module
    docstring) and drop the bulky text.  Every column is looked up by name."""
    ts_cols, bu_cols = records.timeseries_columns(), records.BUDGET
    ts_steps, ts = rawio.read_ave_time_columns(seg / "seg_timeseries.txt", [q.deck for q in ts_cols])
    bu_steps, bu = rawio.read_ave_time_columns(seg / "seg_budget.txt", [q.deck for q in bu_cols])
    if not np.array_equal(bu_steps, ts_steps):
        raise StoreError(f"{seg}: the budget and the time series are not recorded at the same steps")
    fl_steps, _, fl = rawio.read_fluid_profiles(seg / "seg_fluid.txt")
    gp_steps, gp_coord, gp = rawio.read_ave_spatial(seg / "seg_grains.txt",
                                                    ["Ncount", *(q.deck for q in records.GRAIN_PROFILE)])
    text = seg / "seg_snapshots.dump"
    snaps = list(rawio.iter_dump(text) if text.exists() and not (seg / "seg_snapshots.bin").exists()
                 else rawio.iter_binary_dump(seg / "seg_snapshots.bin", records.SNAPSHOT))
    ids = snaps[0]["id"].astype(np.int64) if snaps else np.empty(0, np.int64)
    for before, s in zip(snaps, snaps[1:]):
        if not np.array_equal(s["id"].astype(np.int64), ids):
            # a grain left the box (through its top or floor): say which, where and how fast
            seen = ~np.isin(before["id"].astype(np.int64), s["id"].astype(np.int64))
            where = "; ".join(f"grain {int(i)} at z = {z:.4g} with velocity ({vx:.3g}, {vz:.3g})" for i, z, vx, vz
                              in zip(before["id"][seen], before["z"][seen], before["vx"][seen], before["vz"][seen]))
            raise StoreError(f"{seg}: grains lost between steps {before['step']} and {s['step']} (they left the "
                             f"box): {where or 'ids changed'} at step {before['step']}")
    data = {"ts_steps": ts_steps, **{f"ts_{q.name}": ts[q.deck] for q in ts_cols},
            **{f"ts_{q.name}": bu[q.deck] for q in bu_cols},
            "fl_steps": fl_steps, **{f"fl_{k}": v for k, v in fl.items()},
            "gp_steps": gp_steps, "gp_coord": gp_coord, "gp_bin": np.float64(bin_width),
            "gp_count": gp["Ncount"], **{f"gp_{q.name}": gp[q.deck] for q in records.GRAIN_PROFILE},
            "sn_steps": np.array([s["step"] for s in snaps], np.int64), "sn_id": ids}
    for k in records.SNAPSHOT:
        if k != "id":
            data[f"sn_{k}"] = np.array([s[k] for s in snaps], np.float32) if snaps else np.empty((0, 0), np.float32)
    tmp = seg / "data.tmp.npz"
    with integrity.writing(seg / "data.npz", tmp):
        np.savez_compressed(tmp, **data)
        os.replace(tmp, seg / "data.npz")
    for name in RAW_FILES:
        (seg / name).unlink(missing_ok=True)


class RunStore:
    """One run directory (see the module docstring).  Use as a context manager: entering
    takes the directory's lock (a second process is refused), leaving releases it."""

    def __init__(self, out: Path):
        self.out = Path(out).resolve()  # LIGGGHTS runs inside the segment directories
        self.segdir = self.out / "segments"
        self.state_path = self.out / "state.json"
        self.result_path = self.out / "result.h5"
        self._lock = None
        self._loaded: dict = {}
        self.state = {"segments": []}

    def __enter__(self) -> "RunStore":
        with integrity.writing(self.out / ".lock"):  # a read-only or unwritable --out
            self.out.mkdir(parents=True, exist_ok=True)
            lock = open(self.out / ".lock", "w")
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            raise StoreError(f"{self.out} is in use by another sedtrans process") from None
        self._lock = lock
        return self

    def __exit__(self, *exc):
        if self._lock is not None:
            self._lock.close()
            self._lock = None
        return False

    def claim(self, record: dict) -> None:
        """Record what this directory is a run of (:func:`sedtrans.identity.record` and more);
        refuse a directory of another scene, or one made under another identity schema."""
        stored = self.out / "scene.json"
        if stored.exists():
            old = integrity.read_json(stored, "sedtrans run identity", ("scene",))
            problem = identity.mismatch(old, record)
            if problem:
                raise StoreError(f"{self.out} {problem}")
        atomic_json(stored, record)

    def open_segments(self, origin: int = 0) -> None:
        """Read the completed segments and forget the directories of incomplete ones.

        ``origin``: the step count of the state the run starts from (0 for a bed; the last
        step of another run it continues from).  Steps in ``state.json`` are LIGGGHTS's
        own; :meth:`load` and :attr:`step_end` count from the origin."""
        if self.state_path.exists():
            self.state = integrity.check_state(self.state_path)
        else:
            self.state = {"segments": [], "origin": int(origin)}
        self.state.setdefault("origin", 0)
        self.segdir.mkdir(exist_ok=True)
        done = {s["index"] for s in self.state["segments"]}
        for d in self.segdir.iterdir():
            if d.is_dir() and (not d.name.isdigit() or int(d.name) not in done):
                shutil.rmtree(d)

    @property
    def origin(self) -> int:
        return self.state.get("origin", 0)

    @property
    def step_end(self) -> int:
        """Steps run so far, from the origin."""
        return (self.state["segments"][-1]["step_end"] if self.state["segments"] else self.origin) - self.origin

    def next_segment(self) -> tuple[int, Path]:
        index = len(self.state["segments"])
        seg = self.segdir / f"{index:04d}"
        seg.mkdir()
        return index, seg

    def last_restart(self) -> Path | None:
        """The restart file of the last completed segment (None before the first), checked
        to be the file that segment wrote (:func:`sedtrans.integrity.check_restart`)."""
        path = self._last_restart_path()
        if path is not None:
            integrity.check_restart(path, self.state["segments"][-1].get("restart"))
        return path

    def _last_restart_path(self) -> Path | None:
        if not self.state["segments"]:
            return None
        return self.segdir / f"{self.state['segments'][-1]['index']:04d}" / "segment.restart"

    def complete(self, index: int, seg: Path, steps: int, bin_width: float) -> None:
        """Process a finished segment and add it to the state; drop the restart before it."""
        step0 = self.origin + self.step_end
        process_segment(seg, bin_width)
        atomic_json(seg / "done.json", {"steps": steps})
        previous = self._last_restart_path()
        self.state["segments"].append({"index": index, "step_start": step0, "step_end": step0 + steps,
                                       "restart": integrity.file_digest(seg / "segment.restart")})
        atomic_json(self.state_path, self.state)
        if previous is not None:  # only the last restart is needed to go on
            previous.unlink(missing_ok=True)

    def load(self) -> dict:
        """The processed data of the completed segments, concatenated (a record on a
        segment boundary once); each segment is read from disk once."""
        columns = [f"ts_{q.name}" for q in (*records.timeseries_columns(), *records.BUDGET)]
        for s in self.state["segments"]:
            if s["index"] not in self._loaded:
                path = self.segdir / f"{s['index']:04d}" / "data.npz"
                part = integrity.load_npz(path, ("ts_steps", "fl_steps", "gp_steps", "sn_steps"))
                missing = [k for k in columns if k not in part]
                if missing:  # recorded by an older sedtrans: its segments cannot be joined with new ones
                    raise StoreError(f"{path}: recorded without {', '.join(missing)} (an older sedtrans); "
                                     f"run the scene into a new --out")
                self._loaded[s["index"]] = part
        parts = [self._loaded[s["index"]] for s in self.state["segments"]]
        data = {}
        for prefix in ("ts", "fl", "gp", "sn"):
            key_steps = f"{prefix}_steps"
            steps = np.concatenate([p[key_steps] for p in parts]) - self.origin if parts else np.empty(0, np.int64)
            _, first = np.unique(steps, return_index=True)
            data[key_steps] = steps[first]
            static = {"gp_coord", "gp_bin", "sn_id"}
            names = [k for k in (parts[0] if parts else {}) if k.startswith(prefix + "_")
                     and k != key_steps and k not in static]
            for k in names:
                arrs = [p[k] for p in parts if len(p[key_steps])]
                data[k] = np.concatenate(arrs)[first] if arrs else np.empty(0)
        if parts:
            data["gp_coord"] = parts[0]["gp_coord"]
            data["gp_bin"] = float(parts[0]["gp_bin"])
            data["sn_id"] = parts[0]["sn_id"]
        return data
