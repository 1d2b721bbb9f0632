"""A scripted guide that drives some of the training environments: demonstrations in the replay.

In the curriculum's first stage a policy that cannot steer yet almost never reaches a goal, so the
world model never sees the +100 of reaching one, and the actor learns to stop turning instead (the
spin penalty charges 18 per radian turned; docs/agent.md). A stage may name a guide: environments
``0 .. envs-1`` then act by a scripted policy (``goal_seek_scan``) instead of the agent. Their steps
go into the replay like any other, so the world model learns what reaching a goal pays and the
imagined rollouts start from states near goals; the actor still learns only in imagination.

What the guide's environments do is kept apart from the agent's: their goal attempts do not count
toward a stage's success criterion, their episodes are not logged as the agent's, and the reward
per step of the metric lines is the agent's environments' alone. The guide's own goals and attempts
are counted (``guide_goals``, ``guide_attempts``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avsn.registry import POLICIES

from .policy import Policy, load_policy


@dataclass(frozen=True)
class GuideConfig:
    policy: str  # a policy in avsn.registry.POLICIES that reads target, velocities and lidar_m
    envs: int = 1  # environments 0 .. envs-1 act by it


class GuideError(ValueError):
    """A guide that cannot be built (unknown policy, a count outside 1 .. envs-1)."""


GUIDE_INPUTS = frozenset({"target", "velocities", "lidar_m"})  # what the trainer can hand a guide


def check_guide(cfg: GuideConfig, num_envs: int | None = None) -> None:
    known = POLICIES.names()
    if cfg.policy not in known:
        raise GuideError(f"guide.policy: unknown policy {cfg.policy!r} (known: {', '.join(known)})")
    factory = POLICIES.load(cfg.policy)
    if cfg.policy == "dreamer" or not isinstance(factory, type) or not issubclass(factory, Policy):
        raise GuideError(
            f"guide.policy: {cfg.policy!r} is not a scripted Policy class that declares its inputs "
            "(e.g. goal_seek_scan)"
        )
    wants = set(factory.inputs) - GUIDE_INPUTS
    if wants:
        raise GuideError(
            f"guide.policy: {cfg.policy!r} reads {', '.join(sorted(wants))}; a guide gets only "
            f"{', '.join(sorted(GUIDE_INPUTS))}"
        )
    if cfg.envs < 1 or (num_envs is not None and cfg.envs >= num_envs):
        most = "" if num_envs is None else f" .. {num_envs - 1} (the agent keeps at least one of {num_envs})"
        raise GuideError(f"guide.envs: expected 1{most}, got {cfg.envs}")


class Guide:
    """The guide's policies, one per guided environment (the trainer counts what they achieve:
    its ``guide_outcomes`` are checkpointed and outlive a stage's guide)."""

    def __init__(self, cfg: GuideConfig, num_envs: int):
        check_guide(cfg, num_envs)
        self.cfg = cfg
        self.policies: list[Policy] = [load_policy(cfg.policy) for _ in range(cfg.envs)]

    def guided(self, i: int) -> bool:
        return i < self.cfg.envs

    def steer(
        self,
        action: np.ndarray,
        obs: dict[str, np.ndarray],
        lidar_m: list[np.ndarray | None],
        is_first: np.ndarray,
    ) -> np.ndarray:
        """``action`` [E] with the guided environments' entries replaced by the guide's choices."""
        out = np.array(action, copy=True)
        for i, policy in enumerate(self.policies):
            if is_first[i]:
                policy.reset()
            if lidar_m[i] is None:  # no scan yet (cannot happen after a reset): let the agent act
                continue
            inputs = {"target": obs["target"][i], "velocities": obs["velocities"][i], "lidar_m": lidar_m[i]}
            out[i] = policy.act(inputs).action_index
        return out
