"""AVSN: Active Vision for Social Navigation.

The parts live in their own import packages (``avsn.runtime``, ``avsn.sim``,
``avsn.perception``, ``avsn.agent``, ``avsn.envs``, ``avsn.evaluation``). This
root package is the bottom layer every part may import (docs/architecture.md):
the typed configuration system (:mod:`avsn.config`), the registry
(:mod:`avsn.registry`), checkpoint and atomic-write helpers
(:mod:`avsn.checkpoint`, :mod:`avsn.atomic`) and the contracts between the parts
(:mod:`avsn.camera_model`, :mod:`avsn.action_codec`, :mod:`avsn.command`,
:mod:`avsn.limits`, :mod:`avsn.errors`); and the ``avsn-train`` /
``avsn-dataset`` dispatchers, which sit above everything.
"""

__version__ = "0.1.0"
