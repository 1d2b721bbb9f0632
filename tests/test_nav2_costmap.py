"""Costmap: Nav2's inflation formula, Bresenham ray cells, marking and clearing from a scan."""

from __future__ import annotations

import math

import numpy as np
import pytest

from avsn.agent.nav2.costmap import (
    INSCRIBED,
    LETHAL,
    Costmap,
    GridFrame,
    RollingObstacleGrid,
    bresenham,
    inflate,
    inflation_cost,
    ray_cells,
)
from avsn.agent.nav2.params import CostmapParams

P = CostmapParams()
R_IN = 0.433 / 2  # the rover's inscribed radius


def test_inflation_cost_values_match_nav2_formula():
    # hand-computed from 252 * exp(-3.0 * (d - 0.2165)), truncated to an integer as Nav2's uchar
    d = np.array([0.0, 0.1, 0.2165, 0.25, 0.3, 0.4, 0.55, 0.5501, 1.0])
    decay = [int(252 * math.exp(-3 * (x - R_IN))) for x in (0.25, 0.3, 0.4, 0.55)]
    expected = [254, 253, 253, *decay, 0, 0]
    assert inflation_cost(d, R_IN, 0.55, 3.0).tolist() == expected
    assert expected[6] == 92  # 252 / e at the 0.55 m inflation radius edge


def test_inflate_grid_uses_euclidean_cell_distances():
    obst = np.zeros((41, 41), np.uint8)
    obst[20, 20] = LETHAL
    cost = inflate(obst, 0.05, P)
    yy, xx = np.mgrid[:41, :41]
    dist = np.hypot(xx - 20, yy - 20) * 0.05
    expect = inflation_cost(dist, R_IN, P.inflation_radius_m, P.cost_scaling_factor)
    assert np.array_equal(cost, expect)
    assert cost[20, 20] == LETHAL and cost[20, 24] == INSCRIBED  # 0.20 m < 0.2165 m
    assert cost[20, 25] == int(252 * math.exp(-3 * (0.25 - R_IN)))
    assert cost[20, 32] == 0  # 0.60 m > inflation radius


def test_bresenham_known_line():
    assert bresenham(0, 0, 5, 2) == [(0, 0), (1, 0), (2, 1), (3, 1), (4, 2), (5, 2)]
    assert bresenham(0, 0, 0, -3) == [(0, 0), (0, -1), (0, -2), (0, -3)]
    assert bresenham(2, 2, -1, 5) == [(2, 2), (1, 3), (0, 4), (-1, 5)]


def test_vectorized_rays_equal_bresenham():
    rng = np.random.default_rng(3)
    x0, y0 = 7, -4
    x1 = rng.integers(-60, 60, 200)
    y1 = rng.integers(-60, 60, 200)
    xs, ys, ray = ray_cells(x0, y0, x1, y1)
    for k in range(200):
        got = list(zip(xs[ray == k].tolist(), ys[ray == k].tolist(), strict=True))
        assert got == bresenham(x0, y0, int(x1[k]), int(y1[k]))


def _scan(beams: int, fn) -> np.ndarray:
    ang = -math.pi + np.arange(beams) * 2 * math.pi / beams
    return np.array([fn(a) for a in ang], np.float64)


def test_scan_marks_hits_and_clears_misses():
    grid = RollingObstacleGrid(P)
    pose = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    # a wall at x = 1.0 m ahead (beams within +-30 deg), nothing elsewhere
    ranges = _scan(306, lambda a: 1.0 / math.cos(a) if abs(a) < math.radians(30) else 12.0)
    grid.update(pose, ranges)
    f = grid.frame
    ix, iy = f.to_cell(np.array([1.0 + 1e-6, 0.0]))
    assert grid.data[iy, ix] == LETHAL
    ix, iy = f.to_cell(np.array([0.5, 0.0]))
    assert grid.data[iy, ix] == 0
    # a stale mark behind the robot is cleared by a beam without a return (cleared to max range)
    sx, sy = f.to_cell(np.array([-5.0, 0.0]))
    grid.data[sy, sx] = LETHAL
    grid.update(pose, ranges)
    assert grid.data[sy, sx] == 0
    # the wall disappears: the next scan's beams pass through and clear it
    grid.update(pose, np.full(306, 12.0))
    ix, iy = f.to_cell(np.array([1.0 + 1e-6, 0.0]))
    assert grid.data[iy, ix] == 0


def test_returns_beyond_marking_range_do_not_mark():
    grid = RollingObstacleGrid(P)
    grid.update(np.zeros(6), np.full(306, P.obstacle_max_range_m + 1.0))
    assert not (grid.data == LETHAL).any()


def test_rolling_window_keeps_marks_in_world_frame():
    grid = RollingObstacleGrid(P)
    grid.update(np.zeros(6), np.full(306, 12.0))
    ix, iy = grid.frame.to_cell(np.array([2.0, 1.0]))
    grid.data[iy, ix] = LETHAL
    far = np.array([P.recenter_m + 1.0, 0.0, 0, 0, 0, 0])
    grid.update(far, np.full(306, 0.1))  # recentre; short returns clear nothing near the mark
    ix2, iy2 = grid.frame.to_cell(np.array([2.0, 1.0]))
    assert (ix2, iy2) != (ix, iy)
    assert grid.data[iy2, ix2] == LETHAL


def test_footprint_collision_and_inverse_distance():
    obst = np.zeros((100, 100), np.uint8)
    obst[50, 60] = LETHAL  # an obstacle 0.5 m ahead of a robot at cell (50, 50)
    frame = GridFrame(np.array([0.0, 0.0]), 0.05, (100, 100))
    cm = Costmap.from_obstacles(obst, frame, P)
    centre = frame.to_world(50, 50)
    assert not cm.in_collision(np.array([[*centre, 0.0]]))[0]
    assert cm.in_collision(np.array([[centre[0] + 0.30, centre[1], 0.0]]))[0]  # front edge reaches it
    assert cm.in_collision(np.array([[centre[0] + 0.40, centre[1], 0.0]]))[0]  # inside the footprint
    pt = frame.to_world(54, 50)  # 0.30 m from the obstacle
    assert cm.distance_to_obstacle_m(pt) == pytest.approx(0.30, abs=0.01)
    assert cm.distance_to_obstacle_m(frame.to_world(20, 50)) == math.inf
