"""The sensor-level API: goals, timeouts, truncation, ground truth, several worlds per process."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pybullet as p
import pytest
from sim_worlds import flat_world

from avsn.sim.config import EpisodeConfig, SimConfig
from avsn.sim.simulator import Simulator


def test_goal_reached_pays_and_resamples_from_where_the_robot_stands():
    with Simulator(flat_world(pedestrians=0), windows=()) as sim:
        sim.reset(0)
        sim.place_robot(0.0, 0.0, 0.0)
        sim.set_goal([0.4, 0.0])
        for _ in range(10):
            r = sim.step(0.35, 0.0)
            if r.goal_reached:
                break
        assert r.goal_reached and r.reward.goal == 100.0 and r.truth.goals_reached == 1
        here = r.truth.robot_pose[:2]
        assert np.linalg.norm(r.truth.goal_xy - here) >= 2.0  # a new goal, robot not respawned
        assert 0.09 < here[0] < 0.2 and abs(here[1]) < 1e-9  # it stands where it drove
        assert r.proprio.target[0] == pytest.approx(np.linalg.norm(r.truth.goal_xy - here), abs=1e-5)


def test_progress_reward_and_target_features():
    with Simulator(flat_world(pedestrians=0), windows=()) as sim:
        sim.reset(0)
        sim.place_robot(0.0, 0.0, 0.0)
        sim.set_goal([5.0, 5.0])
        r0 = sim.observe()
        assert r0.proprio.target[1] == pytest.approx(math.pi / 4, abs=1e-6)  # goal to the left
        for _ in range(5):
            r = sim.step(0.7, 0.0)
        assert r.reward.progress > 0 and r.reward.alignment == 0.0  # 45 deg is not aligned
        assert r.reward.velocity == pytest.approx(0.015 * r.proprio.velocities[0])


def test_goal_timeout_respawns_robot_and_pedestrians():
    cfg = SimConfig(episode=EpisodeConfig(goal_timeout_s=1.0, mode="eval"))
    with Simulator(flat_world(pedestrians=1), cfg, windows=()) as sim:
        r = sim.reset(0)
        start, ped = r.truth.robot_pose.copy(), r.truth.ped_xy.copy()
        events = [sim.step(0.0, 0.0) for _ in range(10)]
        assert [e.timed_out for e in events] == [False] * 9 + [True]
        last = events[-1]
        assert last.truth.episode == r.truth.episode + 1 and last.truth.step == 0
        assert not np.allclose(last.truth.robot_pose, start) and not np.allclose(
            last.truth.ped_xy, ped, atol=0.5
        )


def test_training_episodes_truncate():
    cfg = SimConfig(episode=EpisodeConfig(max_steps=5))
    with Simulator(flat_world(pedestrians=0), cfg, windows=()) as sim:
        sim.reset(0)
        assert [sim.step(0.0, 0.0).truncated for _ in range(5)] == [False] * 4 + [True]
    # defaults are the paper's
    assert EpisodeConfig().max_steps == 6000 and EpisodeConfig().goal_timeout_s == 207.0


def test_goal_timeouts_do_not_postpone_the_truncation_of_a_training_episode():
    # a timeout every 3 steps (0.3 s at 10 Hz) respawns the rover; the episode still ends at step 8
    cfg = SimConfig(episode=EpisodeConfig(max_steps=8, goal_timeout_s=0.3))
    with Simulator(flat_world(pedestrians=0), cfg, windows=()) as sim:
        sim.reset(0)
        steps = [sim.step(0.0, 0.0) for _ in range(8)]
        assert sum(s.timed_out for s in steps) == 2
        assert [s.truncated for s in steps] == [False] * 7 + [True]


def test_closest_distances_match_pybullet_closest_points():
    with Simulator(flat_world(pedestrians=3), windows=()) as sim:
        sim.reset(1)
        sim.place_robot(0.0, 0.0, 0.7)
        rng = np.random.default_rng(0)
        rob = sim.rover.state
        for _ in range(10):
            xy = np.array([rob.x, rob.y]) + rng.uniform(-1.5, 1.5, size=(3, 2))
            sim.place_pedestrians(xy)
            r = sim.observe(windows=())
            for k, uid in enumerate(sim.scene.pedestrian_ids):
                pts = p.getClosestPoints(sim.scene.rover_id, uid, 5.0, physicsClientId=sim.client)
                ref = min(pt[8] for pt in pts)
                d = r.truth.ped_dist_m[k]
                if d > 0.02:
                    assert d == pytest.approx(ref, abs=0.02)
                assert r.truth.ped_contact[k] == (d <= 0)


def test_pan_penalty_reaches_the_reward():
    with Simulator(flat_world(pedestrians=0), windows=()) as sim:
        sim.reset(0)
        assert sim.step(0.0, 0.0, panned=True).reward.pan == pytest.approx(-0.02)
        assert sim.step(0.0, 0.0, panned=False).reward.pan == 0.0


def test_several_worlds_in_one_process_are_independent():
    a, b = Simulator("island", windows=(2,)), Simulator("island", windows=(2,))
    try:
        ra, rb = a.reset(3), b.reset(3)
        assert np.array_equal(ra.frame.windows[2].rgb, rb.frame.windows[2].rgb)
        for _ in range(10):
            a.step(0.7, 0.5)
        rb2 = b.observe()
        assert np.array_equal(rb2.truth.robot_pose, rb.truth.robot_pose)
        assert np.array_equal(rb2.frame.windows[2].rgb, rb.frame.windows[2].rgb)
        assert not np.array_equal(a.observe().frame.windows[2].rgb, rb.frame.windows[2].rgb)
    finally:
        a.close()
        b.close()


def test_one_world_stays_under_300_mb():
    # VmHWM, not getrusage's ru_maxrss: Linux carries ru_maxrss across fork + exec, so a child of
    # a pytest process that has loaded torch would report the parent's size
    code = (
        "import re\n"
        "from avsn.sim.simulator import Simulator\n"
        "sim = Simulator('construction', windows=(2, 3), fisheye=True)\n"
        "sim.reset(0)\n"
        "for _ in range(20): sim.step(0.5, 0.2)\n"
        "status = open('/proc/self/status').read()\n"
        "print(re.search(r'VmHWM:\\s+(\\d+) kB', status).group(1))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    rss_mb = int(out.stdout.strip().splitlines()[-1]) / 1024
    assert rss_mb < 300, f"peak RSS {rss_mb:.0f} MB"


def test_world_seed_fixes_layout_across_episodes():
    with Simulator("inspection", windows=(), world_seed=11) as sim:
        sim.reset(0)
        layout = sim.layout
        sim.reset(1)
        assert sim.layout is layout
    cfg = dataclasses.replace(flat_world(0))
    assert cfg.active_pedestrians == 0


def test_near_goals_lie_within_the_curriculums_distance_of_the_rover():
    world = flat_world(pedestrians=0)
    near = dataclasses.replace(
        world, curriculum=dataclasses.replace(world.curriculum, goal_max_distance_m=3.0)
    )
    dists = []
    with Simulator(near, windows=()) as sim:
        for seed in range(5):
            r = sim.reset(seed)
            dists.append(np.linalg.norm(r.truth.goal_xy - r.truth.robot_pose[:2]))
            x, y = r.truth.robot_pose[:2]
            sim.place_robot(x, y, 0.0)
            sim.set_goal([x + 0.4, y])  # reached within a few steps: the next goal is drawn from there
            for _ in range(10):
                r = sim.step(0.35, 0.0)
                if r.goal_reached:
                    break
            assert r.goal_reached
            dists.append(np.linalg.norm(r.truth.goal_xy - r.truth.robot_pose[:2]))
    assert all(2.0 <= d <= 3.0 for d in dists), dists
    with Simulator(world, windows=()) as sim:  # without the knob goals reach across the 14 m area
        far = [
            np.linalg.norm(sim.reset(s).truth.goal_xy - sim.observe().truth.robot_pose[:2]) for s in range(8)
        ]
    assert max(far) > 3.0


def test_a_goal_range_that_is_empty_is_refused_by_name():
    world = flat_world(pedestrians=0)
    bad = dataclasses.replace(
        world, curriculum=dataclasses.replace(world.curriculum, goal_max_distance_m=1.5)
    )
    with pytest.raises(
        ValueError, match=r"goal_max_distance_m \(1.5 m\) must exceed episode.goal_min_distance_m"
    ):
        Simulator(bad, windows=())
    with pytest.raises(ValueError, match=r"curriculum\.goal_max_distance_m must be > 0 m"):
        dataclasses.replace(world.curriculum, goal_max_distance_m=-1.0)
