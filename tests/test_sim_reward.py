"""Reward of paper eq. (5)/(6) against values computed by hand on constructed situations."""

from __future__ import annotations

import math

import pytest

from avsn.sim.config import RewardConfig
from avsn.sim.reward import compute_reward, proxemic_penalty


def reward(**kw):
    args = dict(
        prev_goal_dist_m=5.0,
        goal_dist_m=5.0,
        heading_error_rad=0.0,
        linear_mps=0.0,
        angular_radps=0.0,
        pedestrian_dists_m=(),
        panned=False,
        goal_reached=False,
    )
    args.update(kw)
    return compute_reward(**args)


def test_progress_aligned_forward():
    # dd = 0.07 m (0.7 m/s for 0.1 s), straight at the goal
    r = reward(goal_dist_m=4.93, linear_mps=0.7)
    assert r.progress == pytest.approx(2.0 * 0.07)
    assert r.heading == pytest.approx(0.03)
    assert r.velocity == pytest.approx(0.015 * 0.7)
    assert r.time == pytest.approx(-0.008)
    assert r.alignment == pytest.approx(0.3 * 0.07)
    assert r.spin == 0 and r.proxemic == 0 and r.goal == 0 and r.pan == 0
    assert r.total == pytest.approx(0.14 + 0.03 + 0.0105 - 0.008 + 0.021)


def test_no_alignment_bonus_when_misaligned_or_receding():
    assert reward(goal_dist_m=4.9, heading_error_rad=math.pi / 4 + 0.01).alignment == 0.0
    assert reward(goal_dist_m=4.9, heading_error_rad=-math.pi / 4 + 0.01).alignment == pytest.approx(0.03)
    receding = reward(goal_dist_m=5.1)
    assert receding.alignment == 0.0 and receding.progress == pytest.approx(-0.2)


def test_heading_term_is_linear_in_abs_error():
    assert reward(heading_error_rad=math.pi).heading == pytest.approx(0.0)
    assert reward(heading_error_rad=-math.pi / 2).heading == pytest.approx(0.015)


def test_spin_penalty():
    r = reward(angular_radps=-1.5)
    assert r.spin == pytest.approx(-2.7)
    assert r.total == pytest.approx(-2.7 + 0.03 - 0.008)


@pytest.mark.parametrize(
    "dist, penalty",
    [(0.0, 25.0), (0.49, 25.0), (0.5, 8.0), (0.79, 8.0), (0.8, 2.0), (1.19, 2.0), (1.2, 0.0), (3.0, 0.0)],
)
def test_each_proxemic_zone(dist, penalty):
    assert proxemic_penalty(dist) == penalty
    assert reward(pedestrian_dists_m=[dist]).proxemic == -penalty


def test_proxemic_sums_over_pedestrians():
    assert reward(pedestrian_dists_m=[0.3, 0.6, 1.0]).proxemic == -(25 + 8 + 2)


def test_goal_and_pan():
    r = reward(goal_dist_m=0.25, goal_reached=True, panned=True)
    assert r.goal == 100.0 and r.pan == pytest.approx(-0.02)
    parts = [v for k, v in r.as_dict().items() if k != "total"]
    assert r.total == pytest.approx(sum(parts))


def test_constants_are_configurable():
    cfg = RewardConfig(alpha=1.0, pan_penalty=0.5)
    r = compute_reward(1.0, 0.5, 0.0, 0.0, 0.0, [], True, False, cfg)
    assert r.progress == pytest.approx(0.5) and r.pan == pytest.approx(-0.5)
