"""``avsn-dataset PART ...``: one entry point for every dataset generator.

Like ``avsn-train``, each part registers its generator here by module path and is imported only
when asked for, so one part's dependencies never load for another.
"""

from __future__ import annotations

import importlib
import sys

DATASETS = {
    "attention": "avsn.perception.attention.dataset_cli",
    "detector": "avsn.perception.persondet.data",
}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in DATASETS:
        known = ", ".join(sorted(DATASETS))
        if argv and argv[0] not in ("-h", "--help"):
            print(f"avsn-dataset: unknown part {argv[0]!r}; expected one of: {known}", file=sys.stderr)
            return 2
        print(f"usage: avsn-dataset {{{known}}} [options]   (avsn-dataset PART --help for its options)")
        return 0
    module = importlib.import_module(DATASETS[argv[0]])
    return int(module.main(argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
