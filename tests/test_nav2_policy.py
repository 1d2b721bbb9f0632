"""The Nav2-like policy: loaded by name, its command, the contact layer, and a drive to goals."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from avsn.agent.nav2.recoveries import BackUp
from avsn.agent.policy import available_policies, load_policy


def _inputs(pose, goal, t, ranges=None):
    lidar = np.full(306, 12.0, np.float32) if ranges is None else ranges
    pose = np.asarray(pose, np.float64)
    return {"lidar_m": lidar, "pose": pose, "goal_xy": np.asarray(goal, np.float32), "sim_time_s": t}


def test_registered_and_commands_outside_the_action_space():
    assert {"nav2", "nav2_reverse"} <= set(available_policies())
    for name in ("nav2", "nav2_reverse"):
        pol = load_policy(name)
        assert set(pol.inputs) == {"lidar_m", "pose", "goal_xy", "sim_time_s"}
        pol.reset()
        cmd = pol.act(_inputs([0, 0, 0, 0, 0, 0], [5.0, 0.0], 0.0))
        assert cmd.action_index is None and cmd.vis_window == 2 and cmd.pan == 0
        assert cmd.linear_mps > 0 and abs(cmd.angular_radps) < 0.2  # goal straight ahead


def test_goal_behind_forward_turns_reverse_backs():
    fwd, rev = load_policy("nav2"), load_policy("nav2_reverse")
    c1 = fwd.act(_inputs([0, 0, 0, 0, 0, 0], [-5.0, 0.0], 0.0))
    c2 = rev.act(_inputs([0, 0, 0, 0, 0, 0], [-5.0, 0.0], 0.0))
    assert c1.linear_mps == 0.0 and c1.angular_radps != 0.0
    assert c2.linear_mps < 0.0


def test_pushing_against_an_unseen_obstacle_marks_it_and_backs_up():
    pol = load_policy("nav2")
    for k in range(5):  # the pose does not follow the forward command: something below the scan plane
        pol.act(_inputs([0, 0, 0, 0, 0, 0], [5.0, 0.0], 0.1 * k))
    assert len(pol.contacts) > 0
    assert np.all(pol.contacts[:, 0] > 0.25)  # marked ahead of the bumper
    assert isinstance(pol.behavior, BackUp)
    cmd = pol.act(_inputs([0, 0, 0, 0, 0, 0], [5.0, 0.0], 0.6))
    assert cmd.linear_mps < 0


@pytest.mark.parametrize("name", ["nav2", "nav2_reverse"])
def test_reaches_goals_in_a_world_without_pedestrians(name):
    from avsn.sim.config import CurriculumConfig, EpisodeConfig, SimConfig
    from avsn.sim.layout import load_world
    from avsn.sim.simulator import Simulator

    world = dataclasses.replace(load_world("island"), curriculum=CurriculumConfig(pedestrians=0))
    with Simulator(world, SimConfig(episode=EpisodeConfig(mode="eval")), world_seed=0, windows=()) as sim:
        r = sim.reset(seed=1)
        pol = load_policy(name)
        goals = 0
        for _ in range(900):  # 90 s of sim time
            cmd = pol.act(_inputs(r.truth.robot_pose, r.truth.goal_xy, r.truth.time_s, r.frame.lidar_m))
            r = sim.step(cmd.linear_mps, cmd.angular_radps, windows=())
            goals += r.goal_reached
            assert not r.timed_out
        assert goals >= 2


@pytest.mark.slow
@pytest.mark.parametrize("world_name", ["construction", "island", "inspection"])
def test_ninety_percent_of_goals_without_pedestrians(world_name):
    """The issue's target, on 10 sim minutes per world: >= 90% of finished goals reached."""
    from avsn.envs.sources import SimulatorSource

    src = SimulatorSource(world_name, num_pedestrians=0, world_seed=0)
    pol = load_policy("nav2")
    inputs, _ = src.reset(7)
    goals = timeouts = 0
    for _ in range(6000):
        inputs, info = src.step(pol.act(inputs))
        goals += info["events"]["goal_reached"]
        timeouts += info["events"]["timed_out"]
    src.close()
    assert goals >= 10 and goals / (goals + timeouts) >= 0.9
