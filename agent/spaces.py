"""What the agent knows about observation and action spaces (no gymnasium objects inside the model).

A gymnasium observation space becomes an ordered mapping key -> :class:`ObsKey`, following the
reference encoder's split (``rssm.Encoder``): uint8 boxes of rank 3 (H, W, C) are images for the
CNN, other boxes are vectors (flattened, symlog'd, into the MLP), ``Discrete`` keys are one-hot.
A non-dict space is treated as ``{"obs": space}``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import gymnasium as gym
import numpy as np


class SpaceError(ValueError):
    """A gymnasium space the agent cannot consume (names the key and what was expected)."""


@dataclass(frozen=True)
class ObsKey:
    kind: Literal["image", "vector", "discrete"]
    shape: tuple[int, ...]  # image: (H, W, C); vector: as stored; discrete: ()
    classes: int = 0  # discrete only

    @property
    def size(self) -> int:
        """Width of this key's encoder input (flattened vector / one-hot classes)."""
        return self.classes if self.kind == "discrete" else math.prod(self.shape)


def obs_spec(space: gym.Space) -> dict[str, ObsKey]:
    """Ordered (sorted by key, as the reference concatenates) spec of a dict observation space."""
    spaces = dict(space.spaces) if isinstance(space, gym.spaces.Dict) else {"obs": space}
    spec = {}
    for key in sorted(spaces):
        sub = spaces[key]
        if isinstance(sub, gym.spaces.Discrete):
            if sub.start != 0:
                raise SpaceError(f"observation key {key!r}: Discrete must start at 0, got start={sub.start}")
            spec[key] = ObsKey("discrete", (), int(sub.n))
        elif isinstance(sub, gym.spaces.Box):
            if sub.dtype == np.uint8 and len(sub.shape) == 3:
                spec[key] = ObsKey("image", tuple(int(s) for s in sub.shape))
            else:
                spec[key] = ObsKey("vector", tuple(int(s) for s in sub.shape))
        else:
            raise SpaceError(f"observation key {key!r}: expected Box or Discrete, got {type(sub).__name__}")
    return spec


def action_size(space: gym.Space) -> int:
    """Number of actions of a ``Discrete`` action space (the agent's actor is categorical)."""
    if not isinstance(space, gym.spaces.Discrete) or space.start != 0:
        raise SpaceError(f"action space: expected Discrete(n) starting at 0, got {space}")
    return int(space.n)
