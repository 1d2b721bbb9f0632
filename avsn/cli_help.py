"""One help style for every command: defaults shown after each option, descriptions as written.

Every command builds its parser with :class:`HelpParser` (subcommands inherit it, since argparse
makes subparsers of the parent's class).
"""

from __future__ import annotations

import argparse


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """``(default: ...)`` after every option's help; description and epilog keep their lines."""


class HelpParser(argparse.ArgumentParser):
    def __init__(self, *args, formatter_class=HelpFormatter, **kwargs):
        super().__init__(*args, formatter_class=formatter_class, **kwargs)
