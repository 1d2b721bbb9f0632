"""``avsn-train PART ...``: one entry point for every trainer (see :mod:`avsn.parts_cli`)."""

from __future__ import annotations

import sys

from avsn.parts_cli import run_part
from avsn.registry import TRAIN_PARTS

# The module that registers the AVSN environments (avsn/Inspection-v0, ...): this command layer
# composes the parts, so it tells the agent's trainer which module to import, in itself and in
# every environment worker (a curriculum file names it in its env_modules).
ENV_MODULE = "avsn.envs"


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["agent"] and "--env-module" not in argv:
        argv = [*argv, "--env-module", ENV_MODULE]
    return run_part("avsn-train", TRAIN_PARTS, argv)


if __name__ == "__main__":
    sys.exit(main())
