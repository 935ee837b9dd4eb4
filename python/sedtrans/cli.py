"""Command line interface ``sedtrans``."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import engine


def _demo(args) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    deck = engine.repo_root() / "inputs" / "smoke_bed.in"
    res = engine.run_deck(deck, out, variables={"profile": "profile.txt"})
    print(f"demo: settled-bed run with fix rans/column finished in {res.seconds:.1f} s; "
          f"log {res.log}, fluid profile {out / 'profile.txt'}")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="sedtrans", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("demo", help="run the default scene")
    p.add_argument("--out", default="results/demo", help="output directory (default: results/demo)")
    p.set_defaults(func=_demo)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except engine.LiggghtsError as exc:
        print(f"sedtrans: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
