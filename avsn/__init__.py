"""AVSN: Active Vision for Social Navigation.

The parts live in their own import packages (``avsn.runtime``, ``avsn.sim``,
``avsn.perception``, ``avsn.agent``, ``avsn.evaluation``). This root package
holds only what every part shares: the typed configuration system
(:mod:`avsn.config`).
"""

__version__ = "0.1.0"
