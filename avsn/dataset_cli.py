"""``avsn-dataset PART ...``: one entry point for every dataset generator (see :mod:`avsn.parts_cli`)."""

from __future__ import annotations

import sys

from .parts_cli import run_part

DATASETS = {
    "attention": "avsn.perception.attention.dataset_cli",
    "detector": "avsn.perception.persondet.data",
}


def main(argv: list[str] | None = None) -> int:
    return run_part("avsn-dataset", DATASETS, argv)


if __name__ == "__main__":
    sys.exit(main())
