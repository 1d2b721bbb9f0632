"""``avsn-dataset PART ...``: one entry point for every dataset generator (see :mod:`avsn.parts_cli`)."""

from __future__ import annotations

import sys

from avsn.parts_cli import run_part
from avsn.registry import DATASET_PARTS


def main(argv: list[str] | None = None) -> int:
    return run_part("avsn-dataset", DATASET_PARTS, argv)


if __name__ == "__main__":
    sys.exit(main())
