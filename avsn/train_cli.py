"""``avsn-train PART ...``: one entry point for every trainer (see :mod:`avsn.parts_cli`)."""

from __future__ import annotations

import sys

from .parts_cli import run_part

TRAINERS = {
    "agent": "avsn.agent.train",
    "curriculum": "avsn.agent.curriculum_cli",
    "attention": "avsn.perception.attention.train",
    "detector": "avsn.perception.persondet.train",
}


# The module that registers the AVSN environments: this command layer composes the parts, so the
# agent's trainer is told which module to import (in itself and in every environment worker).
ENV_MODULE = "avsn.sim"


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["agent"] and "--env-module" not in argv:
        argv = [*argv, "--env-module", ENV_MODULE]
    return run_part("avsn-train", TRAINERS, argv)


if __name__ == "__main__":
    sys.exit(main())
