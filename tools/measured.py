"""The committed tables of the measurement tools (tools/window.py, tools/tsat.py): a CSV whose
first line says which tool made it, when, from runs at which commits, with which engine."""
from __future__ import annotations

import argparse
import csv
import datetime
import os
from pathlib import Path


def write_csv(path: Path, rows: list[dict], tool: str, what: str, commits=(), notes: str = "") -> None:
    """``rows`` (one dict a row, the first one's keys the header; floats to 5 digits) under the
    line ``# tools/TOOL: WHAT; made DATE UTC; runs at COMMITS; engine ENGINE; NOTES``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    commits = sorted(set(commits) - {""})
    with open(path, "w", newline="") as fh:
        fh.write(f"# tools/{tool}: {what}; made {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC"
                 f"{'; runs at ' + ' '.join(commits) if commits else ''}; engine "
                 f"{os.environ.get('SEDTRANS_LIGGGHTS', 'the build of the tree')}{'; ' + notes if notes else ''}\n")
        wr = csv.DictWriter(fh, fieldnames=list(rows[0]))
        wr.writeheader()
        for row in rows:
            wr.writerow({k: (f"{v:.5g}" if isinstance(v, float) else v) for k, v in row.items()})


def read_csv(path: Path) -> list[dict]:
    """The rows of a table written by :func:`write_csv` (strings), its provenance line skipped."""
    with open(path) as fh:
        return list(csv.DictReader(line for line in fh if not line.startswith("#")))


def parse_args(doc: str, commands: list[str], default_dir: Path, argv=None, extra=None) -> argparse.Namespace:
    """The command line of a measurement tool: ``COMMAND [--out RUNS] [--dir TABLES]``, where
    ``run`` and ``collect`` need ``--out`` (the run directories, never committed) and ``--dir``
    is the committed tables' folder; ``extra(parser)`` adds a tool's own options."""
    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=commands)
    ap.add_argument("--out", type=Path, help="directory of the runs (never committed)")
    ap.add_argument("--dir", type=Path, default=default_dir,
                    help=f"the committed tables (default {default_dir.relative_to(default_dir.parents[1])})")
    if extra is not None:
        extra(ap)
    a = ap.parse_args(argv)
    if a.what in ("run", "collect") and a.out is None:
        ap.error(f"{a.what} needs --out")
    return a
