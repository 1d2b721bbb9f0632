"""``avsn-train PART ...``: one entry point for every trainer.

Each part registers its trainer here by module path; the module is imported only
when asked for, so ``avsn-train agent`` never imports the perception stack.
"""

from __future__ import annotations

import importlib
import sys

TRAINERS = {
    "agent": "avsn.agent.train",
    "attention": "avsn.perception.attention.train",
    "detector": "avsn.perception.persondet.train",
}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in TRAINERS:
        known = ", ".join(sorted(TRAINERS))
        if argv and argv[0] not in ("-h", "--help"):
            print(f"avsn-train: unknown part {argv[0]!r}; expected one of: {known}", file=sys.stderr)
            return 2
        print(f"usage: avsn-train {{{known}}} [options]   (avsn-train PART --help for its options)")
        return 0
    module = importlib.import_module(TRAINERS[argv[0]])
    return int(module.main(argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
