"""``avsn-train PART ...``: one entry point for every trainer (see :mod:`avsn.parts_cli`)."""

from __future__ import annotations

import sys

# the command layer registers the gymnasium environments (avsn/Inspection-v0, ...) the agent's
# trainer makes by id; only the registration runs here, sim and perception load with an env
import avsn.envs  # noqa: F401
from avsn.parts_cli import run_part
from avsn.registry import TRAIN_PARTS


def main(argv: list[str] | None = None) -> int:
    return run_part("avsn-train", TRAIN_PARTS, argv)


if __name__ == "__main__":
    sys.exit(main())
