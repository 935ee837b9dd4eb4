"""The results store: ``result.h5`` of one run and ``sweep.h5`` of a sweep.

Layout of ``result.h5`` (also in docs/results.md; the summary in :mod:`sedtrans.schema`):

- root attributes: every scene parameter (``scene.<name>``, the flat table of
  :meth:`sedtrans.scene.Scene.to_dict`), every run-control parameter
  (``control.<name>``), ``sedtrans_version``, ``git_commit``, ``created``,
  ``status`` (``steady`` or ``not_steady``), ``bed_key``, ``scene_key`` and
  ``identity_schema`` (:mod:`sedtrans.identity`).
- ``/summary``: scalar datasets, each with a ``units`` attribute.
- ``/profiles``: time-averaged vertical profiles on the fluid grid (``z`` from
  the reference height φ = φ_b/2), and ``/profiles/grains`` on the bins of the
  grain profiles.
- ``/timeseries``: ``t``, ``q`` and the sums they come from.
- ``/snapshots``: sparse per-grain snapshots (``t``, ``id``, ``z``, ``vx``, ``vz``).

A *compact copy* (:func:`write_compact`, the committed archive of :mod:`sedtrans.archive`)
has the root attributes, ``/summary``, ``/profiles`` (and ``/summary_si``) of its result, no ``/timeseries``
and no ``/snapshots`` (the bulk: megabytes per run at the paper's size), and ``/derived``:
the values the report computes from those two, computed by the report's own code
(:func:`sedtrans.paper.derived`), with the root attribute ``compact``.

Files are written under a temporary name and renamed, so a crash never leaves
a half-written file under the final name.
"""
from __future__ import annotations

import datetime
import os
import shutil
import subprocess
from pathlib import Path
from dataclasses import dataclass
from typing import Mapping

import h5py
import numpy as np

from . import __version__, integrity
from .paths import repo_root

__all__ = ["write_result", "write_compact", "COMPACT_NOTE", "COMPACT_DROPS", "read_result", "Result", "git_commit", "atomic_h5",
           "annotate_result", "SweepTable", "read_sweep", "read_store", "FINISHED"]


def git_commit() -> str:
    try:
        out = subprocess.run(["git", "-C", str(repo_root()), "rev-parse", "HEAD"],
                             capture_output=True, text=True, timeout=10)
        return out.stdout.strip() if out.returncode == 0 else "unknown"
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"


class atomic_h5:
    """``with atomic_h5(path) as f:`` writes ``path.tmp`` and renames it on success."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.tmp = self.path.with_name(self.path.name + ".tmp")

    def __enter__(self) -> h5py.File:
        with integrity.writing(self.path, self.tmp):  # a read-only or unwritable directory
            self.file = h5py.File(self.tmp, "w")
        return self.file

    def __exit__(self, exc_type, exc, tb):
        # disk full (on a write or the close): a clear error, the file under the final name untouched
        with integrity.writing(self.path, self.tmp):
            try:
                self.file.close()
            finally:
                if exc_type is not None:
                    self.tmp.unlink(missing_ok=True)
            if exc_type is None:
                with open(self.tmp, "rb") as fh:
                    os.fsync(fh.fileno())
                os.replace(self.tmp, self.path)
        return False


def _attr(value):
    if value is None:
        return "None"
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    return value


def write_result(path: Path, *, scene: Mapping, control: Mapping, attrs: Mapping, summary: Mapping,
                 profiles: Mapping, grain_profiles: Mapping, timeseries: Mapping, snapshots: Mapping,
                 units: Mapping[str, str]) -> Path:
    """Write ``result.h5`` atomically.  ``units`` maps dataset names to unit strings."""
    with atomic_h5(path) as f:
        for k, v in scene.items():
            f.attrs[f"scene.{k}"] = _attr(v)
        for k, v in control.items():
            f.attrs[f"control.{k}"] = _attr(v)
        f.attrs["sedtrans_version"] = __version__
        f.attrs["git_commit"] = git_commit()
        f.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat()
        for k, v in attrs.items():
            f.attrs[k] = _attr(v)
        groups = {"summary": summary, "profiles": profiles, "profiles/grains": grain_profiles,
                  "timeseries": timeseries, "snapshots": snapshots}
        for gname, data in groups.items():
            g = f.require_group(gname)
            for k, v in data.items():
                a = np.asarray(v)
                big = a.ndim >= 2 or a.size > 1000
                ds = g.create_dataset(k, data=a, compression="gzip" if big else None,
                                      shuffle=big)
                unit = units.get(f"{gname}/{k}") or units.get(k)
                if unit:
                    ds.attrs["units"] = unit
    return Path(path)


#: The root attribute that marks a compact copy (:func:`write_compact`), and its text.
COMPACT_NOTE = ("a compact copy (sedtrans.results.write_compact): no /timeseries or /snapshots; /derived holds the "
                "values the report computes from them")


class Result:
    """An opened ``result.h5``: ``r.summary["q_sat"]``, ``r.profiles["u"]``, ``r.attrs``;
    ``r.derived`` the ``/derived`` group of a compact copy (``r.compact``), else empty."""

    def __init__(self, path: Path):
        self.path = Path(path)
        # a truncated, corrupt or foreign file is refused here, naming it (sedtrans.integrity)
        with integrity.open_h5(self.path, "a sedtrans result.h5") as f, integrity.reading(self.path):
            integrity.check_result_file(f, self.path)
            self.attrs = dict(f.attrs)
            self.compact = "compact" in f.attrs
            self.summary = {k: f["summary"][k][()] for k in f["summary"]}
            self.profiles = {k: f["profiles"][k][()] for k in f["profiles"] if isinstance(f["profiles"][k], h5py.Dataset)}
            self.grain_profiles = {k: f["profiles/grains"][k][()] for k in f["profiles/grains"]}
            self._timeseries = {k: f["timeseries"][k][()] for k in f["timeseries"]} if "timeseries" in f else {}
            self.derived = {k: f["derived"][k][()] for k in f["derived"]} if "derived" in f else {}
            self.units = {}
            for g in ("summary", "profiles", "profiles/grains", "timeseries", "derived"):
                for k in f[g] if g in f else ():
                    if isinstance(f[g][k], h5py.Dataset) and "units" in f[g][k].attrs:
                        self.units[f"{g}/{k}"] = f[g][k].attrs["units"]

    def _whole(self, what: str) -> None:
        if self.compact:
            raise ValueError(f"{self.path}: {COMPACT_NOTE}, so it has no {what}: use the run's own result.h5")

    @property
    def timeseries(self) -> dict:
        """The time series (``t``, ``q`` and the sums); a compact copy has none."""
        self._whole("time series")
        return self._timeseries

    def snapshots(self) -> dict:
        """The per-grain snapshots (read on demand: they are the bulk of the file); a compact
        copy has none."""
        self._whole("snapshots")
        with integrity.open_h5(self.path, "a sedtrans result.h5") as f, integrity.reading(self.path):
            return {k: f["snapshots"][k][()] for k in f["snapshots"]}

    @property
    def scene(self) -> dict:
        return {k[6:]: v for k, v in self.attrs.items() if k.startswith("scene.")}

    def __repr__(self) -> str:
        s = self.summary
        return (f"Result({self.path}, q_sat={s.get('q_sat', float('nan')):.4g} "
                f"± {s.get('q_sat_err', float('nan')):.2g})")


def read_result(path: Path) -> Result:
    return Result(path)


#: The groups a compact copy leaves out: the bulk of a result.
COMPACT_DROPS = ("timeseries", "snapshots", "derived")


def write_compact(source: Path, path: Path, derived: Mapping[str, tuple]) -> Path:
    """Write a compact copy of the result ``source`` to ``path``, atomically: its root
    attributes and every group as they are (``/summary``, ``/profiles`` with
    ``/profiles/grains``, ``/summary_si`` of a scene in SI units) but ``/timeseries`` and
    ``/snapshots``, and ``derived`` (name -> ``(value, units)``) as the group ``/derived``;
    the root attribute ``compact`` says so (:data:`COMPACT_NOTE`)."""
    source = Path(source)
    with integrity.open_h5(source, "a sedtrans result.h5") as src, atomic_h5(path) as f:
        integrity.check_result_file(src, source)
        for k, v in src.attrs.items():
            f.attrs[k] = v
        f.attrs["compact"] = COMPACT_NOTE
        for g in src:
            if g not in COMPACT_DROPS:
                src.copy(src[g], f, name=g)
        g = f.create_group("derived")
        for k, (v, unit) in derived.items():
            a = np.asarray(v)
            big = a.size > 1000
            g.create_dataset(k, data=a, compression="gzip" if big else None, shuffle=big).attrs["units"] = unit
    return Path(path)


def annotate_result(path: Path, attrs: Mapping, group: str | None = None,
                    values: Mapping[str, tuple] | None = None) -> Path:
    """Add root attributes and a group of scalar datasets to a finished ``result.h5``.

    ``values`` maps a dataset name to ``(value, units)``; the group is replaced if it
    exists, so annotating twice gives the same file.  The file is copied, changed and
    renamed, so a crash leaves either the old or the new file, never a half-written one.
    """
    path = Path(path)
    tmp = path.with_name(path.name + ".annotate.tmp")
    try:
        with integrity.writing(path, tmp):  # disk full, read-only: the result stays as it was
            shutil.copyfile(path, tmp)
        with integrity.writing(path, tmp), h5py.File(tmp, "a") as f:
            for k, v in attrs.items():
                f.attrs[k] = _attr(v)
            if group is not None:
                if group in f:
                    del f[group]
                g = f.create_group(group)
                for k, (v, unit) in (values or {}).items():
                    g.create_dataset(k, data=v).attrs["units"] = unit
        with integrity.writing(path, tmp), open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
            os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


#: Row statuses of a sweep table whose scene has a result file.
FINISHED = ("steady", "not_steady")


@dataclass
class SweepTable:
    """A sweep's table (``sweep.h5``) as arrays: one entry per run, in table order.

    ``t["shields"]``, ``t["q_sat"]`` are float arrays (NaN where a run has no
    result); text columns (``status``, ``branch``, ``directory``, ...) are arrays of
    str.  ``t.result_paths`` gives each run's ``result.h5`` (None without one) and
    :meth:`result` opens it; :meth:`select` keeps the rows that match.
    """

    path: Path
    columns: dict
    units: dict

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self.columns:
            raise KeyError(f"{self.path}: no column {name!r}; columns: {', '.join(self.columns)}")
        return self.columns[name]

    def __contains__(self, name: str) -> bool:
        return name in self.columns

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0

    @property
    def finished(self) -> np.ndarray:
        """Boolean mask of the runs with a result."""
        return np.isin(self["status"], FINISHED)

    @property
    def result_paths(self) -> list:
        return [self.path / d / "result.h5" if ok else None for d, ok in zip(self["directory"], self.finished)]

    def result(self, i: int) -> Result:
        p = self.result_paths[i]
        if p is None:
            raise ValueError(f"{self.path}: run {i} ({self['directory'][i]}) has no result (status "
                             f"{self['status'][i]})")
        return Result(p)

    def select(self, mask=None, **equal) -> "SweepTable":
        """The rows where ``mask`` is true and every ``column=value`` holds (e.g.
        ``t.select(branch="down", density_ratio=2.0)``), in table order."""
        keep = np.ones(len(self), bool) if mask is None else np.asarray(mask, bool).copy()
        for name, value in equal.items():
            keep &= self[name] == value
        return SweepTable(self.path, {k: v[keep] for k, v in self.columns.items()}, self.units)


def read_sweep(path: Path) -> SweepTable:
    """The table of a sweep directory (or of its ``sweep.h5``), as written by
    :func:`sedtrans.sweep.collect`: scene parameters, summary columns, status and
    directory of every run, with the ``units`` of the columns that have them."""
    path = Path(path)
    h5 = path / "sweep.h5" if path.is_dir() else path
    if not h5.exists():
        raise ValueError(f"{h5}: no sweep table (run the sweep first, or give a sweep directory)")
    columns, unit = {}, {}
    with integrity.open_h5(h5, "a sedtrans sweep.h5") as f, integrity.reading(h5):
        integrity.check_sweep_file(f, h5)
        for name in f.attrs["columns"]:
            ds = f[name]
            if ds.dtype.kind in "fiu":
                columns[name] = ds[()].astype(float)
            else:
                columns[name] = np.array([x.decode() if isinstance(x, bytes) else str(x) for x in ds[()]], dtype=str)
            if "units" in ds.attrs:
                unit[name] = ds.attrs["units"]
    return SweepTable(h5.parent.resolve(), columns, unit)


def read_store(root: Path) -> dict:
    """Every sweep under a campaign store: ``{name: SweepTable}`` for each subdirectory of
    ``root`` holding a ``sweep.h5`` (name = the subdirectory's name), sorted by name."""
    root = Path(root)
    if not root.is_dir():
        raise ValueError(f"{root}: no such store directory")
    return {d.name: read_sweep(d) for d in sorted(root.iterdir()) if (d / "sweep.h5").exists()}
