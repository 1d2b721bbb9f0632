"""The rover: acceleration limits, terrain following, and it cannot pass through obstacles."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from avsn.sim.config import RoverConfig
from avsn.sim.rover import Rover
from avsn.sim.simulator import Simulator
from avsn.sim.terrain import Terrain


def _flat_terrain(slope_x=0.0):
    xs = np.arange(-10, 11, 1.0)
    gx, _ = np.meshgrid(xs, xs)
    return Terrain(math.tan(slope_x) * gx, -10.0, -10.0, 1.0)


def _inside_rect(points, rect):
    """Independent point-in-oriented-rectangle test."""
    x, y, hx, hy, yaw = rect
    d = points - np.array([x, y])
    lx = d[:, 0] * math.cos(yaw) + d[:, 1] * math.sin(yaw)
    ly = -d[:, 0] * math.sin(yaw) + d[:, 1] * math.cos(yaw)
    return (np.abs(lx) < hx) & (np.abs(ly) < hy)


def _rover_outline(state, cfg, n=40):
    t = np.linspace(-1, 1, n)
    hx, hy = cfg.length_m / 2, cfg.width_m / 2
    local = np.concatenate([np.stack([t * hx, np.full(n, s * hy)], 1) for s in (-1, 1)])
    local = np.concatenate([local] + [np.stack([np.full(n, s * hx), t * hy], 1) for s in (-1, 1)])
    c, s = math.cos(state.yaw), math.sin(state.yaw)
    return local @ np.array([[c, s], [-s, c]]) + np.array([state.x, state.y])


def test_acceleration_limits():
    cfg = RoverConfig()
    rover = Rover(cfg, _flat_terrain(), np.zeros((0, 3)), np.zeros((0, 5)))
    rover.place(0, 0, 0)
    rover.step(0.7, 0.0, 0.1, 240.0)
    assert rover.state.cmd_linear == pytest.approx(cfg.max_linear_accel_mps2 * 0.1)
    for _ in range(10):
        rover.step(0.7, 2.0, 0.1, 240.0)
    assert rover.state.linear == pytest.approx(0.7, abs=0.02)
    assert rover.state.angular == pytest.approx(2.0, abs=0.02)
    rover.step(-0.5, 0.0, 0.1, 240.0)  # cannot reverse in one step
    assert rover.state.cmd_linear == pytest.approx(0.7 - 0.15)


@pytest.mark.parametrize("yaw, pitch_sign, roll_sign", [(0.0, -1, 0), (math.pi / 2, 0, -1), (math.pi, 1, 0)])
def test_follows_slope(yaw, pitch_sign, roll_sign):
    slope = math.radians(10)
    rover = Rover(RoverConfig(), _flat_terrain(slope), np.zeros((0, 3)), np.zeros((0, 5)))
    rover.place(1.0, 2.0, yaw)
    s = rover.state
    # uphill along +x: nose up is negative pitch (REP-103); facing +y the left side is downhill
    assert s.pitch == pytest.approx(pitch_sign * slope, abs=1e-6)
    assert s.roll == pytest.approx(roll_sign * slope, abs=1e-6)
    assert s.z == pytest.approx(math.tan(slope) * 1.0, abs=1e-6)


@pytest.mark.parametrize("yaw", [0.0, 0.3, -0.6])
def test_blocked_by_wall(yaw):
    cfg = RoverConfig()
    wall = np.array([[2.0, 0.0, 0.1, 50.0, yaw]])  # long: the rover cannot go around it
    post = np.array([[0.0, 2.0, 0.3]])
    rover = Rover(cfg, _flat_terrain(), post, wall)
    rover.place(0.0, 0.0, 0.0)
    blocked_steps = 0
    for k in range(300):
        rover.step(0.7, 0.8 * math.sin(k / 10), 0.1, 240.0)
        blocked_steps += rover.state.blocked
        outline = _rover_outline(rover.state, cfg)
        assert not _inside_rect(outline, wall[0]).any(), f"rover inside the wall at step {k}"
        assert (np.linalg.norm(outline - post[0, :2], axis=1) >= post[0, 2] - 1e-9).all()
    normal = np.array([math.cos(yaw), math.sin(yaw)])
    assert (np.array([rover.state.x, rover.state.y]) - wall[0, :2]) @ normal < 0  # still on its side
    assert blocked_steps > 10


def test_simulated_rover_never_penetrates_obstacles():
    """Random driving in the cluttered Construction world, checked with pybullet's own geometry."""
    with Simulator("construction", windows=()) as sim:
        sim.reset(2)
        rng = np.random.default_rng(0)
        blocked = 0
        for k in range(300):
            if k % 20 == 0:
                cmd = (rng.choice([-0.5, 0.35, 0.7]), rng.uniform(-1.5, 1.5))
            r = sim.step(*cmd)
            blocked += r.truth.blocked
            for uid in sim.scene.obstacle_ids + sim.scene.wall_ids:
                pts = p.getClosestPoints(sim.scene.rover_id, uid, 0.0, physicsClientId=sim.client)
                assert all(pt[8] > -0.02 for pt in pts), (
                    f"penetration {min(pt[8] for pt in pts):.3f} m at step {k}"
                )
        assert blocked > 0, "the drive should have bumped into something"
