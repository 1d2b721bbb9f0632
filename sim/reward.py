"""The reward of paper section 3.3.1 (equations 5 and 6) plus the pan penalty of 3.4.

A pure function of the step's quantities, so each term can be checked by hand:

    R = alpha*dd + beta*(1 - |theta|/pi) + gamma*v - delta*|omega| - epsilon
        - sum_i P(d_i) + kappa*dd*1[dd > 0 and |theta| < pi/4] + R_goal*1[success]
        - 0.02*1[pan != 0]
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

from avsn.sim.config import RewardConfig

PAPER_REWARD = RewardConfig()  # the paper's constants


@dataclasses.dataclass(frozen=True)
class RewardTerms:
    """Every term of the reward with its sign applied; ``total`` is their sum."""

    progress: float
    heading: float
    velocity: float
    spin: float
    time: float
    proxemic: float
    alignment: float
    goal: float
    pan: float
    total: float

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


def proxemic_penalty(dist_m: float, cfg: RewardConfig = PAPER_REWARD) -> float:
    """P(d) of equation (6): the penalty of the innermost zone that contains ``dist_m``."""
    for zone_m, penalty in zip(cfg.proxemic_zones_m, cfg.proxemic_penalties, strict=True):
        if dist_m < zone_m:
            return penalty
    return 0.0


def compute_reward(
    prev_goal_dist_m: float,
    goal_dist_m: float,
    heading_error_rad: float,
    linear_mps: float,
    angular_radps: float,
    pedestrian_dists_m: Sequence[float],
    panned: bool,
    goal_reached: bool,
    cfg: RewardConfig = PAPER_REWARD,
) -> RewardTerms:
    """Equation (5). ``heading_error_rad`` in [-pi, pi]; distances surface to surface."""
    dd = prev_goal_dist_m - goal_dist_m
    theta = abs(heading_error_rad)
    aligned = dd > 0 and theta < cfg.aligned_rad
    terms = dict(
        progress=cfg.alpha * dd,
        heading=cfg.beta * (1.0 - theta / math.pi),
        velocity=cfg.gamma * linear_mps,
        spin=-cfg.delta * abs(angular_radps),
        time=-cfg.epsilon,
        proxemic=-sum(proxemic_penalty(d, cfg) for d in pedestrian_dists_m),
        alignment=cfg.kappa * dd if aligned else 0.0,
        goal=cfg.goal_reward if goal_reached else 0.0,
        pan=-cfg.pan_penalty if panned else 0.0,
    )
    return RewardTerms(**terms, total=sum(terms.values()))
