"""Error types that more than one part raises or catches (docs/architecture.md, "Contracts").

- :class:`Unavailable`: something a configuration names (trained weights, a checkpoint, an
  optional package) cannot be used in this installation. Callers that can do without it (the
  evaluation reports a condition *missing*) catch this type by name; everything else is a bug.
- :class:`CheckpointFormatError`: a weights or checkpoint file of another kind or version than
  expected, or one that holds code (raised by :mod:`avsn.checkpoint`; defined here so that a
  caller can catch it without importing torch).
- :class:`TooManyPedestrians`: a world with more pedestrians than the blocks hold
  (:data:`avsn.limits.MAX_PEDESTRIANS`), refused when the world is loaded. It is a
  :class:`~avsn.config.ConfigError`, so commands that validate configs up front (exit 2) treat it
  like any other bad value.
"""

from __future__ import annotations

from avsn.config import ConfigError
from avsn.limits import MAX_PEDESTRIANS


class Unavailable(RuntimeError):
    """A named resource (weights, a checkpoint, an optional package) cannot be used here."""


class CheckpointFormatError(ValueError):
    """A checkpoint file is of another kind or version than the caller expected."""


class TooManyPedestrians(ConfigError):
    """A world asks for more pedestrians than :data:`avsn.limits.MAX_PEDESTRIANS`."""

    def __init__(
        self, source: str, count: int, limit: int = MAX_PEDESTRIANS, path: str = "pedestrians.count"
    ):
        self.count, self.limit = int(count), int(limit)
        super().__init__(
            path,
            f"{count} pedestrians, but the blocks hold at most {limit} (avsn.limits.MAX_PEDESTRIANS)",
            source,
        )
