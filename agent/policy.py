"""The policy interface every driver of the rover implements (docs/architecture.md, "Policies").

A :class:`Policy` declares the ``inputs`` it reads (observation keys, or block names such as
``lidar_scan``; the keys are in :mod:`avsn.command`), has ``reset()`` (a new episode: recurrent
state cleared, view window back to the center), and ``act(inputs) -> Command``. A
:class:`~avsn.command.Command` carries the discrete action index (or ``None`` for policies outside
the 180-way space), the linear and angular velocity, the next ``vis_window`` and the pan applied.
Policies are created by name through :func:`load_policy`, the same way in the ``rl`` role, the
environments and the evaluation runner:

    policy = load_policy("dreamer", checkpoint="runs/avsn/policy.pt")
    policy = load_policy("random", seed=0)
    policy.reset(); cmd = policy.act(observation)

The names are the table :data:`avsn.registry.POLICIES` (``"module:attr"``, imported when asked
for), so this interface module imports no implementation. A user's own class is named by its
``"package.module:Class"`` path, or added to the same table with :func:`register_policy`.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from avsn import action_codec as codec
from avsn.command import Command
from avsn.registry import POLICIES, UnknownNameError


class Policy(abc.ABC):
    """Base class: subclasses set ``inputs`` and implement :meth:`act`."""

    name: str = "policy"
    inputs: tuple[str, ...] = ()

    def __init__(self, fixed_gaze: bool = False):
        self.vis_window = codec.CENTER_WINDOW
        # the Attention ablation's gaze (paper 4): every action with its pan held, as in
        # AVSNEnv(fixed_gaze=True), so that a run outside the environment (the runtime's rl role)
        # keeps the center window and charges no pan penalty (the sim reads it from the index)
        self.fixed_gaze = bool(fixed_gaze)

    def reset(self) -> None:
        """Start of an episode: forget recurrent state; the view returns to the center window."""
        self.vis_window = codec.CENTER_WINDOW

    @abc.abstractmethod
    def act(self, inputs: Mapping[str, Any]) -> Command: ...

    def _command(self, index: int) -> Command:
        if self.fixed_gaze:
            index = codec.hold_pan(index)
        cmd = Command.from_action(index, self.vis_window)
        self.vis_window = cmd.vis_window
        return cmd


class PolicyNotFound(UnknownNameError, KeyError):
    """No policy registered under the requested name."""

    def __str__(self) -> str:  # KeyError would print the message quoted
        return str(self.args[0]) if self.args else ""


def register_policy(name: str) -> Callable[[Callable[..., Policy]], Callable[..., Policy]]:
    """Add a user's top-level class or factory to :data:`avsn.registry.POLICIES` under ``name``."""

    def deco(factory: Callable[..., Policy]) -> Callable[..., Policy]:
        POLICIES.register(name, f"{factory.__module__}:{factory.__qualname__}")
        return factory

    return deco


def available_policies() -> list[str]:
    return list(POLICIES.names())


def load_policy(name: str, **kwargs) -> Policy:
    """Create the policy registered as ``name`` with ``kwargs`` (e.g. ``checkpoint=...``)."""
    try:
        factory = POLICIES.load(name)
    except UnknownNameError as e:
        raise PolicyNotFound(str(e)) from None
    return factory(**kwargs)


class RandomPolicy(Policy):
    """Uniform over the 180 actions: the trivial baseline. Reads nothing."""

    name = "random"
    inputs = ()

    def __init__(self, seed: int | None = None, num_actions: int = codec.NUM_ACTIONS):
        super().__init__()
        self.num_actions = num_actions
        self.rng = np.random.default_rng(seed)

    def act(self, inputs: Mapping[str, Any]) -> Command:
        index = int(self.rng.integers(0, self.num_actions))
        if self.num_actions == codec.NUM_ACTIONS:
            return self._command(index)
        return Command(index, 0.0, 0.0, self.vis_window, 0)
