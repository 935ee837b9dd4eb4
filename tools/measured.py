"""The committed tables of the measurement tools (tools/window.py, tools/tsat.py): a CSV whose
first line says which tool made it, when, from runs at which commits, with which engine."""
from __future__ import annotations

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
