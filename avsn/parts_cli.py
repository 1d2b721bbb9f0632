"""What ``avsn-train PART`` and ``avsn-dataset PART`` share: a command per part, found by name.

The parts are the tables :data:`avsn.registry.TRAIN_PARTS` and :data:`avsn.registry.DATASET_PARTS`
(``"module:main"``); a part's module is imported only when asked for, so one part's command never
imports another part's stack (``avsn-train agent`` never loads perception).
"""

from __future__ import annotations

import sys

from avsn.registry import Registry


def run_part(prog: str, parts: Registry, argv: list[str] | None = None) -> int:
    """Run ``parts[argv[0]](argv[1:])``; usage on no part or ``--help``, exit 2 on an unknown one."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in parts:
        known = ", ".join(parts.names())
        if argv and argv[0] not in ("-h", "--help"):
            print(f"{prog}: unknown part {argv[0]!r}; expected one of: {known}", file=sys.stderr)
            return 2
        print(f"usage: {prog} {{{known}}} [options]   ({prog} PART --help for its options)")
        return 0
    main = parts.load(argv[0], where=prog)
    return int(main(argv[1:]) or 0)
