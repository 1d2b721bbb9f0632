"""The paper's evaluation conditions (Table 1) and what each needs to run.

A condition names a policy (loaded with :func:`avsn.agent.policy.load_policy`) and the environment
settings it is evaluated under. The learned conditions need a trained DreamerV3 policy: the one
shipped in ``avsn/agent/policies/`` (:mod:`avsn.agent.shipped`) or a ``checkpoint=`` given
(Attention, Active Vision and No Social Nav run with the shipped attention model as their heat
source); without one a condition is *missing*: it is listed as such in every table, never filled in by another
policy.
"""

from __future__ import annotations

import dataclasses
import re
from typing import Any

from avsn.agent.shipped import shipped_policy
from avsn.errors import Unavailable

WORLDS = ("construction", "island", "inspection")  # the order of the paper's tables


@dataclasses.dataclass(frozen=True)
class Condition:
    name: str  # as the paper names it
    policy: str | None  # registered policy name; None: needs a checkpoint we do not have
    policy_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)
    env_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)
    needs: str = ""  # what is missing when policy is None
    samples: bool = False  # the policy samples its actions: each run gets its own seeded generator

    def load_kwargs(self, episode_seed: int) -> dict[str, Any]:
        """The keyword arguments of ``load_policy`` for a run from ``episode_seed``. A sampling
        policy gets ``seed=episode_seed``: its draws then depend on the run alone, not on what its
        worker process ran before (torch's global generator)."""
        return {**self.policy_kwargs, "seed": episode_seed} if self.samples else dict(self.policy_kwargs)

    @property
    def slug(self) -> str:
        return re.sub(r"[^a-z0-9]+", "_", self.name.lower()).strip("_")


CONDITIONS: dict[str, Condition] = {
    c.name: c
    for c in (
        Condition("Nav2 (forward)", "nav2"),
        Condition("Nav2 (w/reverse)", "nav2_reverse"),
        Condition("YOLO+Depth", None, needs="a trained DreamerV3 checkpoint with detector+depth, no heat"),
        Condition("No Social Nav", None, env_kwargs={"heat": "attention"},
                  needs="a trained DreamerV3 checkpoint without the proxemic reward"),
        Condition("Attention", None, env_kwargs={"heat": "attention", "fixed_gaze": True},
                  needs="a trained DreamerV3 checkpoint (heat: the shipped attention model)"),
        Condition("Active Vision", None, env_kwargs={"heat": "attention"},
                  needs="a trained DreamerV3 checkpoint (heat: the shipped attention model)"),
    )
}  # fmt: skip

TABLE_LABELS = {"Attention": "Attention (ours)", "Active Vision": "Active Vision (ours)"}


class UnknownCondition(KeyError):
    pass


def get_condition(name: str, checkpoint: str | None = None) -> Condition:
    """The condition called ``name``; a checkpoint makes a learned condition runnable (policy dreamer)."""
    if name not in CONDITIONS:
        raise UnknownCondition(f"unknown condition {name!r}; the paper's are: {', '.join(CONDITIONS)}")
    cond = CONDITIONS[name]
    if cond.policy is None and checkpoint is None:
        try:  # a learned condition runs with its shipped policy when the package has one
            checkpoint = str(shipped_policy(name))
        except Unavailable as e:
            return dataclasses.replace(cond, needs=f"{cond.needs}: {e}")
    if checkpoint is not None and cond.policy is None:
        kwargs = {"checkpoint": checkpoint}
        cond = dataclasses.replace(cond, policy="dreamer", policy_kwargs=kwargs, samples=True)
    return cond
