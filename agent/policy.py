"""The policy interface every driver of the rover implements (ARCHITECTURE.md, "Policies").

A :class:`Policy` declares the ``inputs`` it reads (observation keys, or block names such as
``lidar_scan``), has ``reset()`` (a new episode: recurrent state cleared, view window back to the
center), and ``act(inputs) -> Command``. A :class:`Command` carries the discrete action index (or
``None`` for policies outside the 180-way space), the linear and angular velocity, the next
``vis_window`` and the pan applied. Policies are created by name through :func:`load_policy`, the
same way in the ``rl`` role, the environments and the evaluation runner:

    policy = load_policy("dreamer", checkpoint="runs/avsn/policy.pt")
    policy = load_policy("random", seed=0)
    policy.reset(); cmd = policy.act(observation)

Other parts register their policies with :func:`register_policy` (e.g. the Nav2-like baseline).

What a policy may read (its ``inputs``) is one flat mapping, built the same way everywhere:

- the paper's observation keys (section 3.4): ``fused_image`` uint8 [96,96,3], ``heat_vector``
  float32 [192], ``vis_window`` int (0..4), ``imu`` float32 [3], ``target`` float32 [2],
  ``velocities`` float32 [2];
- the sensor keys of :data:`SENSOR_KEYS`: ``lidar_m`` float32 [306] (beam k at azimuth
  -pi + k 2pi/306 in the robot frame), ``pose`` float64 [6] (x_m, y_m, z_m, roll, pitch, yaw;
  localization is given, as Nav2 would have from AMCL), ``goal_xy`` float32 [2] (world frame),
  ``sim_time_s`` float.

In one process, :func:`policy_inputs` merges an environment's observation with its
``info["sensors"]``; the ``rl`` role fills the same keys from ``r1_observation``, ``lidar_scan``
and ``robot_state``.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import action_codec as codec

OBSERVATION_KEYS = ("fused_image", "heat_vector", "vis_window", "imu", "target", "velocities")
SENSOR_KEYS = ("lidar_m", "pose", "goal_xy", "sim_time_s")


def policy_inputs(observation: Mapping[str, Any], info: Mapping[str, Any]) -> dict[str, Any]:
    """The mapping a policy's ``act`` reads, from an environment's observation and ``info``."""
    sensors = info.get("sensors", {})
    clash = set(observation) & set(sensors)
    if clash:
        raise KeyError(f"policy inputs: keys {sorted(clash)} are both in the observation and info['sensors']")
    return {**observation, **sensors}


@dataclass(frozen=True)
class Command:
    """What a policy asks of the rover for one control step (the content of ``r1_action``)."""

    action_index: int | None  # 0..179, or None for policies outside the discrete action space
    linear_mps: float
    angular_radps: float
    vis_window: int  # the window (0..4) for the next frame
    pan: int = 0  # the change applied to the window index this step: -1, 0 or +1

    @classmethod
    def from_action(cls, index: int, vis_window: int) -> Command:
        """Decode a 180-way action index (through :mod:`action_codec`) taken while at ``vis_window``."""
        act = codec.decode(index)
        nxt = codec.apply_pan(vis_window, act.pan_i)
        return cls(act.index, act.linear_mps, act.angular_radps, nxt, nxt - int(vis_window))


class Policy(abc.ABC):
    """Base class: subclasses set ``inputs`` and implement :meth:`act`."""

    name: str = "policy"
    inputs: tuple[str, ...] = ()

    def __init__(self):
        self.vis_window = codec.CENTER_WINDOW

    def reset(self) -> None:
        """Start of an episode: forget recurrent state; the view returns to the center window."""
        self.vis_window = codec.CENTER_WINDOW

    @abc.abstractmethod
    def act(self, inputs: Mapping[str, Any]) -> Command: ...

    def _command(self, index: int) -> Command:
        cmd = Command.from_action(index, self.vis_window)
        self.vis_window = cmd.vis_window
        return cmd


class PolicyNotFound(KeyError):
    """No policy registered under the requested name."""


_REGISTRY: dict[str, Callable[..., Policy]] = {}


def register_policy(name: str) -> Callable[[Callable[..., Policy]], Callable[..., Policy]]:
    def deco(factory: Callable[..., Policy]) -> Callable[..., Policy]:
        if name in _REGISTRY and _REGISTRY[name] is not factory:
            raise ValueError(f"policy {name!r} is already registered")
        _REGISTRY[name] = factory
        return factory

    return deco


def available_policies() -> list[str]:
    return sorted(_REGISTRY)


def load_policy(name: str, **kwargs) -> Policy:
    """Create the policy registered as ``name`` with ``kwargs`` (e.g. ``checkpoint=...``)."""
    if name not in _REGISTRY:
        raise PolicyNotFound(f"unknown policy {name!r}; registered: {', '.join(available_policies())}")
    return _REGISTRY[name](**kwargs)


@register_policy("random")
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


@register_policy("dreamer")
def _load_dreamer(**kwargs) -> Policy:
    from .dreamer_policy import DreamerPolicy

    return DreamerPolicy(**kwargs)


@register_policy("nav2")
def _load_nav2(**kwargs) -> Policy:
    from .nav2.policy import make_nav2

    return make_nav2(**kwargs)


@register_policy("nav2_reverse")
def _load_nav2_reverse(**kwargs) -> Policy:
    from .nav2.policy import make_nav2_reverse

    return make_nav2_reverse(**kwargs)


@register_policy("goal_seek_scan")
def _load_goal_seek_scan(**kwargs) -> Policy:
    from .scripted import GoalSeekScanPolicy

    return GoalSeekScanPolicy(**kwargs)
