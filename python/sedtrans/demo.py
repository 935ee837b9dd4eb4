"""``make demo``: the project's main job on its default scene."""
from __future__ import annotations

import sys

from . import cli

__all__ = ["main"]


def main() -> int:
    return cli.main(["demo"])


if __name__ == "__main__":
    sys.exit(main())
