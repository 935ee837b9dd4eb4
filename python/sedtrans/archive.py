"""The committed archive of a campaign: each finished sweep's compact store under ``reproduce/store/``.

A campaign store (``results/reproduce``) is git-ignored and gone on a new machine.  Its
archive (:func:`sedtrans.paths.archive_dir`: ``reproduce/store/<campaign>/``) is committed,
one directory per sweep with the store's own layout::

    reproduce/store/full/<sweep>/sweep.json       the spec the sweep was run from
    reproduce/store/full/<sweep>/sweep.h5, .csv   the sweep table, as sedtrans.sweep.collect wrote it
    reproduce/store/full/<sweep>/scenes/<run>/result.h5   a compact copy of each finished run

A compact copy (:func:`sedtrans.results.write_compact`) keeps a result's attributes, summary
and profiles, drops its time series and snapshots (at the paper's size ~1.3 MB and tens of
MB per run) and holds in ``/derived`` what the report computes from them, computed by the
report's own functions (:func:`sedtrans.paper.derived`): the report of an archive is the
report of its store (``python -m sedtrans.reproduce report`` reads any of the two).

Rules:

- a sweep is archived when it is *complete*: every run of its table finished (``steady``,
  ``not_steady``) or ``failed`` (kept as a row with its error and no result; a campaign
  that ran it again already retried it); a sweep with a run ``pending`` or ``submitted``
  is not;
- an archive is never replaced by a store of the same spec with fewer finished runs
  (bad input never loses results), nor rewritten when its table is unchanged and its
  ``/derived`` groups hold what the report reads (:data:`sedtrans.paper.DERIVED`); a complete
  sweep of another spec replaces it (the old one stays in git's history);
- a campaign takes a sweep from the archive (:func:`taken`) when the archive's spec is the
  sweep file's, its runs are the spec's (the same scene keys: a change of a default or of
  the scene identity runs it again) and it is complete; it does not run it.

Each sweep is written into ``.<sweep>.new`` beside its archive (every result through
:func:`sedtrans.results.atomic_h5`) and swapped in by two renames; an interrupted swap is
repaired by the next call.
"""
from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np

from . import paper, sweep
from .results import FINISHED, read_result, read_sweep, write_compact

__all__ = ["COMPLETE", "complete", "taken", "archive_sweep", "archive_campaign"]

#: Row statuses of a complete sweep: its runs finished, or failed (kept as rows with their error).
COMPLETE = (*FINISHED, "failed")


def complete(table) -> bool:
    """Whether every run of a sweep table is finished or failed (none pending or submitted)."""
    return bool(len(table)) and bool(np.isin(table["status"], COMPLETE).all())


def _differing_keys(a: dict, b: dict) -> list[str]:
    """The keys (``table.key``, one level down) whose values differ between two specs."""
    out = []
    for top in sorted(set(a) | set(b)):
        x, y = a.get(top), b.get(top)
        if isinstance(x, dict) and isinstance(y, dict):
            out += [f"{top}.{k}" for k in sorted(set(x) | set(y)) if x.get(k) != y.get(k)]
        elif x != y:
            out.append(top)
    return out


def _difference(record: dict, directories: list, target: Path) -> str:
    """What differs between a sweep (its spec as ``sweep.json`` holds it and its runs'
    directories) and the archived sweep ``target``; "" when it is the same sweep."""
    keys = _differing_keys(record, json.loads((target / "sweep.json").read_text()))
    if keys:
        return f"its spec differs ({', '.join(keys)})"
    archived = read_sweep(target)["directory"].tolist()
    if list(directories) != archived:
        changed = sum(a != b for a, b in zip(directories, archived)) + abs(len(directories) - len(archived))
        return (f"its runs differ ({changed} of {len(directories)} scene directories: a default or the scene "
                "identity changed)")
    return ""


def taken(spec: sweep.SweepSpec, target: Path) -> tuple[bool, str]:
    """Whether a campaign takes this sweep from its archive ``target`` instead of running it.

    Returns ``(True, "")`` when the archive holds the sweep of ``spec`` complete; else
    ``(False, why)``, ``why`` empty when there is no archive of it."""
    target = Path(target)
    if not (target / "sweep.h5").exists():
        return False, ""
    planned = [str(e.directory(target).relative_to(target)) for e in sweep.entries(spec)]
    why = _difference(sweep.spec_record(spec), planned, target)
    if why:
        return False, why
    if not complete(read_sweep(target)):
        return False, "it is not complete"
    return True, ""


def _repair(target: Path) -> None:
    """Finish or undo an interrupted swap (see the module docstring)."""
    new, old = _beside(target, "new"), _beside(target, "old")
    if old.exists():
        if target.exists():
            shutil.rmtree(old)
        else:
            os.replace(old, target)
    if new.exists():
        shutil.rmtree(new)


def _beside(target: Path, what: str) -> Path:
    return target.parent / f".{target.name}.{what}"


def _current(table) -> bool:
    """Whether every compact copy of an archived table holds the ``/derived`` values the
    report reads now (:data:`sedtrans.paper.DERIVED`): else it is archived again."""
    return all(set(read_result(p).derived) == set(paper.DERIVED) for p in table.result_paths if p is not None)


def _finished(table) -> int:
    return int(np.isin(table["status"], FINISHED).sum())


def archive_sweep(source: Path, target: Path) -> tuple[str, str]:
    """Archive the sweep directory ``source`` into ``target`` (see the module docstring).

    Returns
    -------
    (action, message)
        ``action`` one of ``written``, ``unchanged``, ``kept`` (the archive has more finished
        runs), ``incomplete`` (not archived), and a sentence saying why.
    """
    source, target = Path(source), Path(target)
    _repair(target)
    table = read_sweep(source)
    if not complete(table):
        left = int((~np.isin(table["status"], COMPLETE)).sum())
        return "incomplete", f"{left} of {len(table)} runs not finished: not archived"
    runs, failed = _finished(table), int((table["status"] == "failed").sum())
    what = f"{runs} finished run(s)" + (f", {failed} failed" if failed else "")
    replaces = ""
    if (target / "sweep.h5").exists():
        old = read_sweep(target)
        differs = _difference(json.loads((source / "sweep.json").read_text()), table["directory"].tolist(), target)
        if not differs:
            if _finished(old) > runs:
                return "kept", (f"the archive has {_finished(old)} finished runs, the store {runs}: kept (an archive "
                                "is never replaced by fewer finished runs)")
            if (source / "sweep.csv").read_bytes() == (target / "sweep.csv").read_bytes() and _current(old):
                return "unchanged", f"{what}, as archived"
        else:
            replaces = f"; replaces the archive of another sweep ({differs})"
    new = _beside(target, "new")
    new.mkdir(parents=True)
    for name in ("sweep.json", "sweep.h5", "sweep.csv"):
        shutil.copyfile(source / name, new / name)
    for d, path in zip(table["directory"], table.result_paths):
        if path is not None:
            (new / d).mkdir(parents=True, exist_ok=True)
            write_compact(path, new / d / "result.h5", paper.derived(read_result(path)))
    if target.exists():
        os.replace(target, _beside(target, "old"))
    os.replace(new, target)
    _repair(target)
    size = sum(p.stat().st_size for p in target.rglob("*") if p.is_file())
    return "written", f"{what}, {size / 1e6:.2f} MB{replaces}"


def archive_campaign(store: Path, archive: Path, names=None, log=None) -> dict:
    """Archive every sweep of the campaign store ``store`` (or those in ``names``) into
    ``archive/<name>`` (:func:`archive_sweep`); print one line per sweep to ``log`` (stdout
    by default).  Returns ``{name: (action, message)}``."""
    store, archive = Path(store), Path(archive)
    names = sorted(d.name for d in store.iterdir() if (d / "sweep.h5").exists()) if names is None else names
    out = {}
    for name in names:
        if not (store / name / "sweep.h5").exists():
            out[name] = ("incomplete", "no sweep table in the store: not archived")
        else:
            out[name] = archive_sweep(store / name, archive / name)
        print(f"  archive {name}: {out[name][0]}: {out[name][1]}", file=log, flush=True)
    return out
