"""Where the evaluation's units run: one interface, a backend per way of running them.

A backend takes the units still to do and yields each unit's summary as it finishes (any order),
calling ``on_steps(n)`` as sim steps are done (for the progress bar). Every unit is stored in the
run folder (``units/<id>.npz`` + ``.json``) before its summary is yielded; a summary with an
``"error"`` key is a condition that could not be built, and stores nothing. The runner
(:func:`avsn.evaluation.runner.run`) plans, skips finished units and handles the summaries,
whatever the backend, so the run folder and its records are the same with each.

- ``local`` (:class:`~avsn.evaluation.backends.local.LocalBackend`, the default): spawned worker
  processes on this machine; needs no Ray.
- ``ray`` (:class:`~avsn.evaluation.backends.ray_backend.RayBackend`): one Ray task per unit,
  retried when it fails or its node dies; needs the ``ray`` extra. Imported only when asked for.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, Any, Protocol

from avsn.registry import Registry

if TYPE_CHECKING:
    from ..runner import EvalSettings, Unit

BACKENDS = Registry(
    "evaluation backend",
    {
        "local": "avsn.evaluation.backends.local:LocalBackend",
        "ray": "avsn.evaluation.backends.ray_backend:RayBackend",
    },
)


class UnitBackend(Protocol):
    def run_units(
        self, units: Sequence[Unit], settings: EvalSettings, on_steps: Callable[[int], Any]
    ) -> Iterator[dict[str, Any]]: ...
