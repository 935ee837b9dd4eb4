"""The tiny committed store of the report's regeneration test (tests/test_archive.py).

    .venv/bin/python tests/data/make_tiny_store.py           # the expected report only
    .venv/bin/python tests/data/make_tiny_store.py --store   # the store too (seed 1), then the report

``tests/data/tiny-store/`` is the archive (:mod:`sedtrans.archive`) of a synthetic store
(:mod:`sedtrans.synthetic`, seed 1) of four sweeps with few runs each, and
``tests/data/tiny-store/REPRODUCTION.md`` the report made from it, which the test regenerates
byte for byte.  When a change of the report's code changes what the report says, run this
without ``--store`` and read the diff of the expected report: the store stays as committed.
"""
from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

from sedtrans import archive, reproduce, synthetic

HERE = Path(__file__).resolve().parent
STORE = HERE / "tiny-store"
#: A few runs of each kind the report reads: the water flux law and its walk, the air flux
#: law, a density ratio above 100 and one exchange run (each compact result is 40-70 kB).
SWEEPS = {
    "water": {**synthetic.SWEEPS["water"], "grid": {"shields": [0.16, 0.25, 0.3, 0.4, 0.5]},
              "walk": {"parameter": "shields", "direction": "down"}},
    "air": {**synthetic.SWEEPS["air"], "grid": {"shields": [0.01, 0.015, 0.02, 0.04]},
            "walk": {"parameter": "shields", "direction": "down"}},
    "exchange": {**synthetic.SWEEPS["exchange"], "grid": {"shields": [0.4]}},
}


def main(argv) -> int:
    if "--store" in argv:
        with tempfile.TemporaryDirectory() as tmp:
            full = synthetic.write_store(Path(tmp) / "store", seed=1, sweeps=SWEEPS)
            shutil.rmtree(STORE, ignore_errors=True)
            archive.archive_campaign(full, STORE)
    with tempfile.TemporaryDirectory() as tmp:   # the figures are not committed: only their links
        out = reproduce.write_report(STORE, Path(tmp) / "REPRODUCTION.md", Path(tmp) / "figures")
        shutil.copyfile(out, STORE / "REPRODUCTION.md")
    size = sum(p.stat().st_size for p in STORE.rglob("*") if p.is_file())
    print(f"{STORE}: {size / 1e3:.0f} kB")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
