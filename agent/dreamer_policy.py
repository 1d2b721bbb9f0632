"""The DreamerV3 agent behind the :class:`~avsn.agent.policy.Policy` interface.

Loads a weights-only policy file (``policy.pt`` of a training run, see :mod:`.weights`), keeps the
RSSM state and the previous action inside, and turns one observation dict (the keys the agent was
trained on, unbatched) into a :class:`Command`. With the 180-way AVSN action space the index is
decoded through :mod:`action_codec`; with any other discrete space (e.g. CartPole) the command
carries only the index.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from avsn import action_codec as codec
from avsn.command import Command

from .dreamer import Dreamer
from .policy import Policy
from .shipped import shipped_policy
from .weights import load_policy_file


class DreamerPolicy(Policy):
    name = "dreamer"

    def __init__(
        self,
        checkpoint: str | Path | None = None,
        model: Dreamer | None = None,
        greedy: bool = False,
        seed: int | None = None,
        fixed_gaze: bool = False,
    ):
        super().__init__(fixed_gaze)
        if model is None:
            # no checkpoint: the shipped Active Vision policy (Unavailable while none ships)
            model, self.meta = load_policy_file(checkpoint if checkpoint is not None else shipped_policy())
        else:
            self.meta = {}
        self.model = model.eval()
        self.inputs = tuple(self.model.spec)
        self.greedy = greedy
        self.generator = torch.Generator().manual_seed(seed) if seed is not None else None
        self.state = None
        self.first = True

    def reset(self) -> None:
        super().reset()
        self.state = self.model.initial_state(1)
        self.first = True

    def _batch(self, inputs: Mapping[str, Any]) -> dict[str, torch.Tensor]:
        out = {}
        for k, key in self.model.spec.items():
            if k not in inputs:
                raise KeyError(
                    f"DreamerPolicy: observation is missing key {k!r}; expected {list(self.inputs)}"
                )
            x = np.asarray(inputs[k])
            if key.kind == "image":
                t = torch.from_numpy(np.ascontiguousarray(x, np.uint8))
            elif key.kind == "discrete":
                t = torch.tensor(int(x), dtype=torch.int64)
            else:
                t = torch.from_numpy(np.ascontiguousarray(x, np.float32))
            out[k] = t[None]
        return out

    @torch.no_grad()
    def act(self, inputs: Mapping[str, Any]) -> Command:
        if self.state is None:
            self.reset()
        obs = self._batch(inputs)
        is_first = torch.tensor([self.first])
        action, self.state = self.model.act(
            obs, is_first, self.state, greedy=self.greedy, generator=self.generator
        )
        self.first = False
        index = int(action[0])
        if self.model.num_actions == codec.NUM_ACTIONS:
            return self._command(index)
        return Command(index, 0.0, 0.0, self.vis_window, 0)
