"""Smac-2D-like A*: optimal against networkx shortest paths; blocked starts and goals."""

from __future__ import annotations

import itertools
import math

import networkx as nx
import numpy as np
import pytest

from avsn.agent.nav2.costmap import INSCRIBED, LETHAL, Costmap, GridFrame
from avsn.agent.nav2.params import CostmapParams, PlannerParams
from avsn.agent.nav2.planner import GoalBlocked, NoPathFound, Smac2DPlanner, StartBlocked, astar


def _graph(cost: np.ndarray, mult: float) -> nx.DiGraph:
    """The same search graph built independently: edge u->v costs |move| + mult * cost(v) / 252."""
    h, w = cost.shape
    g = nx.DiGraph()
    for y in range(h):
        for x in range(w):
            if cost[y, x] >= INSCRIBED:
                continue
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    nx_, ny_ = x + dx, y + dy
                    if (dx or dy) and 0 <= nx_ < w and 0 <= ny_ < h and cost[ny_, nx_] < INSCRIBED:
                        step = math.sqrt(2) if dx and dy else 1.0
                        g.add_edge((x, y), (nx_, ny_), weight=step + mult * cost[ny_, nx_] / 252.0)
    return g


def _path_cost(cells, cost, mult):
    total = 0.0
    for (x0, y0), (x1, y1) in itertools.pairwise(cells):
        assert max(abs(x1 - x0), abs(y1 - y0)) == 1  # 8-connected moves
        assert cost[y1, x1] < INSCRIBED
        total += math.hypot(x1 - x0, y1 - y0) + mult * cost[y1, x1] / 252.0
    return total


@pytest.mark.parametrize("seed", range(8))
def test_astar_is_optimal_on_random_grids(seed):
    rng = np.random.default_rng(seed)
    h, w = 18, 23
    cost = rng.integers(0, 253, size=(h, w)).astype(np.uint8)
    cost[rng.random((h, w)) < 0.25] = LETHAL
    free = np.argwhere(cost < INSCRIBED)
    g = _graph(cost, 2.0)
    for _ in range(5):
        (sy, sx), (gy, gx) = free[rng.integers(len(free), size=2)]
        try:
            ref = nx.dijkstra_path_length(g, (sx, sy), (gx, gy))
        except (nx.NetworkXNoPath, nx.NodeNotFound):
            with pytest.raises(NoPathFound):
                astar(cost, (sx, sy), (gx, gy), 2.0)
            continue
        path = astar(cost, (sx, sy), (gx, gy), 2.0)
        assert path.cells[0] == (sx, sy) and path.cells[-1] == (gx, gy)
        assert path.cost == pytest.approx(ref, rel=1e-9)
        assert _path_cost(path.cells, cost, 2.0) == pytest.approx(ref, rel=1e-9)


def test_cost_aware_path_detours_around_high_cost():
    cost = np.zeros((11, 21), np.uint8)
    # an expensive band 5 cells wide (about 2 per cell) with a cheap way round (about 3.3 longer)
    cost[2:9, 8:13] = 250
    straight = astar(cost, (0, 5), (20, 5), 0.0)
    aware = astar(cost, (0, 5), (20, 5), 2.0)
    assert (10, 5) in straight.cells
    assert all(cost[y, x] == 0 for x, y in aware.cells)


def test_start_and_goal_blocked():
    cost = np.zeros((10, 10), np.uint8)
    cost[5, 5] = LETHAL
    with pytest.raises(StartBlocked):
        astar(cost, (5, 5), (0, 0))
    with pytest.raises(GoalBlocked):
        astar(cost, (0, 0), (5, 5), tolerance_cells=0.0)


def test_blocked_goal_goes_to_nearest_free_cell_within_tolerance():
    cost = np.zeros((12, 12), np.uint8)
    cost[5:8, 5:8] = INSCRIBED  # a pedestrian's inscribed zone over the goal
    path = astar(cost, (0, 6), (6, 6), tolerance_cells=2.5)
    assert not path.reached_goal
    end = path.cells[-1]
    assert end == (4, 6)  # the nearest traversable cell, 2 cells from the goal
    with pytest.raises(GoalBlocked):
        astar(cost, (0, 6), (6, 6), tolerance_cells=1.0)


def test_unreachable_goal_is_a_clear_failure():
    cost = np.zeros((12, 12), np.uint8)
    cost[:, 6] = LETHAL  # a wall across the map
    with pytest.raises(NoPathFound, match="search space exhausted"):
        astar(cost, (1, 1), (10, 10))


def test_unreachable_goal_within_tolerance_ends_at_nearest_reached_cell():
    cost = np.zeros((12, 12), np.uint8)
    cost[:, 6] = LETHAL
    path = astar(cost, (1, 5), (7, 5), tolerance_cells=2.0)
    assert path.cells[-1] == (5, 5) and not path.reached_goal


def test_planner_in_world_coordinates():
    frame = GridFrame(np.array([-5.0, -5.0]), 0.1, (100, 100))
    cm = Costmap(np.zeros((100, 100), np.uint8), frame, CostmapParams())
    plan = Smac2DPlanner(PlannerParams()).plan(cm, (-3.0, 0.02), (3.0, 0.02))
    assert plan.reached_goal
    assert np.allclose(plan.xy[0], (-3.0, 0.02)) and np.allclose(plan.xy[-1], (3.0, 0.02))
    assert np.all(np.abs(plan.xy[:, 1] - 0.02) < 0.1)  # straight along y = 0
