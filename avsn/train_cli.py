"""``avsn-train PART ...``: one entry point for every trainer (see :mod:`avsn.parts_cli`)."""

from __future__ import annotations

import sys

from .parts_cli import run_part

TRAINERS = {
    "agent": "avsn.agent.train",
    "attention": "avsn.perception.attention.train",
    "detector": "avsn.perception.persondet.train",
}


def main(argv: list[str] | None = None) -> int:
    return run_part("avsn-train", TRAINERS, argv)


if __name__ == "__main__":
    sys.exit(main())
