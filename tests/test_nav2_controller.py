"""Regulated Pure Pursuit: straight and curved paths, regulation, rotate-to-heading, reverse, collisions."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from avsn.agent.nav2.controller import CollisionImminent, RegulatedPurePursuit, lookahead_point
from avsn.agent.nav2.costmap import LETHAL, Costmap, GridFrame
from avsn.agent.nav2.params import ControllerParams, CostmapParams

P = ControllerParams()


def _line(x0, x1, y=0.0, n=200):
    return np.stack([np.linspace(x0, x1, n), np.full(n, y)], 1)


def _arc(radius, start_deg=-90.0, span_deg=180.0, n=400):
    a = np.deg2rad(np.linspace(start_deg, start_deg + span_deg, n))
    return np.stack([radius * np.cos(a), radius * np.sin(a) + radius], 1)  # starts at (0, 0) heading +x


def _free_costmap(size_m=20.0):
    n = int(size_m / 0.05)
    return Costmap(
        np.zeros((n, n), np.uint8), GridFrame(np.array([-size_m / 2] * 2), 0.05, (n, n)), CostmapParams()
    )


def test_lookahead_point_interpolates_on_the_circle():
    path = np.array([[0.0, 0.0], [0.4, 0.0], [0.4, 1.0]])
    p = lookahead_point(path, 0.6)
    assert np.hypot(*p) == pytest.approx(0.6)
    assert p[0] == pytest.approx(0.4) and p[1] == pytest.approx(math.sqrt(0.36 - 0.16))


def test_straight_path_full_speed_no_turn():
    ctrl = RegulatedPurePursuit(P)
    out = ctrl.compute((0.0, 0.0, 0.0), _line(0, 5), _free_costmap())
    assert out.mode == "track"
    assert out.linear_mps == pytest.approx(P.desired_linear_vel)
    assert out.angular_radps == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("radius", [2.0, 0.6])
def test_curved_path_curvature_and_regulated_speed(radius):
    ctrl = RegulatedPurePursuit(P)
    out = ctrl.compute((0.0, 0.0, 0.0), _arc(radius), _free_costmap())
    # pure pursuit on a circle through the robot tangent to its heading: curvature = 1 / radius
    assert out.angular_radps / out.linear_mps == pytest.approx(1.0 / radius, rel=0.02)
    expect_v = P.desired_linear_vel * min(1.0, radius / P.regulated_linear_scaling_min_radius)
    assert out.linear_mps == pytest.approx(max(expect_v, P.regulated_linear_scaling_min_speed), rel=0.02)


def test_closed_loop_tracks_a_curve():
    ctrl = RegulatedPurePursuit(P)
    path = _arc(1.5, span_deg=150)
    x, y, yaw, dt = 0.0, 0.0, 0.0, 0.1
    errors = []
    for _ in range(150):
        out = ctrl.compute((x, y, yaw), path, _free_costmap())
        yaw += out.angular_radps * dt / 2
        x += out.linear_mps * math.cos(yaw) * dt
        y += out.linear_mps * math.sin(yaw) * dt
        yaw += out.angular_radps * dt / 2
        errors.append(np.hypot(path[:, 0] - x, path[:, 1] - y).min())
        if out.remaining_m < 0.05:
            break
    assert np.hypot(x - path[-1, 0], y - path[-1, 1]) < 0.15
    assert max(errors) < 0.1


def test_approach_slows_down_near_the_end():
    ctrl = RegulatedPurePursuit(P)
    out = ctrl.compute((0.0, 0.0, 0.0), _line(0, 0.3, n=20), _free_costmap())
    assert out.linear_mps == pytest.approx(
        P.desired_linear_vel * 0.3 / P.approach_velocity_scaling_dist, rel=0.05
    )


def test_path_behind_forward_variant_rotates_in_place():
    ctrl = RegulatedPurePursuit(P)
    out = ctrl.compute((0.0, 0.0, 0.0), _line(0, -5), _free_costmap())
    assert out.mode == "rotate" and out.linear_mps == 0.0
    # angular acceleration limit: at most 3.2 rad/s^2 * 0.1 s from rest
    assert abs(out.angular_radps) == pytest.approx(P.max_angular_accel / P.control_hz)


def test_path_behind_reverse_variant_drives_backwards():
    ctrl = RegulatedPurePursuit(dataclasses.replace(P, allow_reversing=True))
    out = ctrl.compute((0.0, 0.0, 0.0), _line(0, -5), _free_costmap())
    assert out.mode == "reverse"
    assert out.linear_mps == pytest.approx(-P.desired_linear_vel)
    assert out.angular_radps == pytest.approx(0.0, abs=1e-9)


def test_obstacle_on_the_arc_is_a_collision():
    cm = _free_costmap()
    ix, iy = cm.frame.to_cell(np.array([0.7, 0.0]))
    cm.cost[iy, ix] = LETHAL
    with pytest.raises(CollisionImminent):
        RegulatedPurePursuit(P).compute((0.0, 0.0, 0.0), _line(0, 5), cm)
    ix, iy = cm.frame.to_cell(np.array([0.7, 1.0]))  # beside the path: free
    cm2 = _free_costmap()
    cm2.cost[iy, ix] = LETHAL
    RegulatedPurePursuit(P).compute((0.0, 0.0, 0.0), _line(0, 5), cm2)
