"""A Smac-2D-like global planner: cost-aware 8-connected A* on the inflated costmap (paper 3.6).

As Smac 2D (docs.nav2.org, "Smac 2D Planner"): a move to a neighbour costs its length in cells
(1 or sqrt 2) plus ``cost_travel_multiplier * cost / 252`` of the cell entered; cells at or above
INSCRIBED (253) are not traversable (the inscribed circle would touch an obstacle); the heuristic
is the Euclidean distance, admissible and consistent because every move costs at least its length,
so the first time the goal is popped its path is optimal. Ties in f prefer the node nearer the goal.

Blocked goals: when the goal cell is not traversable, the target becomes the nearest traversable
cell within ``tolerance_m``; when the target cannot be reached, the path ends at the reached cell
nearest the goal if that lies within ``tolerance_m``. Otherwise planning fails with a
:class:`PlanningError` saying why (start blocked, goal blocked, no path).
"""

from __future__ import annotations

import dataclasses
import heapq
import math

import numpy as np

from .costmap import INSCRIBED, MAX_NON_OBSTACLE, Costmap, GridFrame
from .params import PlannerParams

SQRT2 = math.sqrt(2.0)
_MOVES = (
    (1, 0, 1.0),
    (-1, 0, 1.0),
    (0, 1, 1.0),
    (0, -1, 1.0),
    (1, 1, SQRT2),
    (1, -1, SQRT2),
    (-1, 1, SQRT2),
    (-1, -1, SQRT2),
)


class PlanningError(RuntimeError):
    """No usable path; the message says which end (or the search) failed."""


class StartBlocked(PlanningError):
    pass


class GoalBlocked(PlanningError):
    pass


class NoPathFound(PlanningError):
    pass


@dataclasses.dataclass
class GridPath:
    cells: list[tuple[int, int]]  # (ix, iy) from start to end
    cost: float  # in cell units: sum of move lengths + multiplier * cost / 252
    expansions: int
    reached_goal: bool  # False: ended at a cell within tolerance of a blocked or unreachable goal


def astar(
    cost: np.ndarray,
    start: tuple[int, int],
    goal: tuple[int, int],
    cost_travel_multiplier: float = 2.0,
    tolerance_cells: float = 0.0,
    max_iterations: int = 1_000_000,
) -> GridPath:
    """Cost-aware A* over ``cost`` uint8 [H,W] from cell ``start`` to cell ``goal`` (both (ix, iy))."""
    h, w = cost.shape
    sx, sy = start
    gx, gy = goal
    if not (0 <= sx < w and 0 <= sy < h):
        raise StartBlocked(f"start cell {start} is outside the {w} x {h} costmap")
    if cost[sy, sx] >= INSCRIBED:
        raise StartBlocked(f"start cell {start} is occupied (cost {int(cost[sy, sx])} >= {INSCRIBED})")
    target = _target_cell(cost, goal, tolerance_cells, start)
    tx, ty = target
    flat = cost.ravel()
    blocked = (flat >= INSCRIBED).tolist()
    penalty = (flat.astype(np.float64) * (cost_travel_multiplier / MAX_NON_OBSTACLE)).tolist()
    inf = math.inf
    g = [inf] * (h * w)
    parent = [-1] * (h * w)
    s = sy * w + sx
    t = ty * w + tx
    g[s] = 0.0
    hyp = math.hypot
    heap = [(hyp(tx - sx, ty - sy), hyp(tx - sx, ty - sy), 0.0, s)]
    best_idx, best_d = s, hyp(gx - sx, gy - sy)
    expansions = 0
    while heap:
        _, _, gc, cur = heapq.heappop(heap)
        if gc > g[cur]:
            continue  # stale entry: this node was reached more cheaply since
        cy, cx = divmod(cur, w)
        if cur == t:
            return GridPath(_unwind(parent, t, w), gc, expansions, target == tuple(goal))
        expansions += 1
        if expansions > max_iterations:
            break
        d_goal = hyp(gx - cx, gy - cy)
        if d_goal < best_d:
            best_idx, best_d = cur, d_goal
        for dx, dy, step in _MOVES:
            nx, ny = cx + dx, cy + dy
            if nx < 0 or ny < 0 or nx >= w or ny >= h:
                continue
            nb = ny * w + nx
            if blocked[nb]:
                continue
            ng = gc + step + penalty[nb]
            if ng < g[nb]:
                g[nb] = ng
                parent[nb] = cur
                hn = hyp(tx - nx, ty - ny)
                heapq.heappush(heap, (ng + hn, hn, ng, nb))
    if best_d <= tolerance_cells:
        return GridPath(_unwind(parent, best_idx, w), g[best_idx], expansions, False)
    why = "iteration limit reached" if expansions > max_iterations else "search space exhausted"
    raise NoPathFound(
        f"no path from cell {start} to cell {tuple(goal)} ({why} after {expansions} expansions)"
    )


def _target_cell(cost: np.ndarray, goal: tuple[int, int], tolerance_cells: float, start) -> tuple[int, int]:
    """The goal cell, or the traversable cell nearest to it within tolerance (ties: nearer the start)."""
    h, w = cost.shape
    gx, gy = goal
    if 0 <= gx < w and 0 <= gy < h and cost[gy, gx] < INSCRIBED:
        return int(gx), int(gy)
    r = math.floor(tolerance_cells)
    best, best_d = None, (math.inf, math.inf)
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            x, y = gx + dx, gy + dy
            d = (math.hypot(dx, dy), math.hypot(x - start[0], y - start[1]))
            if (
                d[0] <= tolerance_cells
                and d < best_d
                and 0 <= x < w
                and 0 <= y < h
                and cost[y, x] < INSCRIBED
            ):
                best, best_d = (int(x), int(y)), d
    if best is None:
        inside = 0 <= gx < w and 0 <= gy < h
        what = f"occupied (cost {int(cost[gy, gx])})" if inside else f"outside the {w} x {h} costmap"
        raise GoalBlocked(f"goal cell {tuple(goal)} is {what} and no free cell lies within tolerance")
    return best


def _unwind(parent: list[int], idx: int, w: int) -> list[tuple[int, int]]:
    out = []
    while idx >= 0:
        y, x = divmod(idx, w)
        out.append((x, y))
        idx = parent[idx]
    return out[::-1]


def downsample(cost: np.ndarray, frame: GridFrame, factor: int) -> tuple[np.ndarray, GridFrame]:
    """Smac's costmap downsampler: each coarse cell takes the highest value of its block.

    The policy applies it to the obstacle layer before inflating (Smac applies it to the inflated
    costmap): the same costs up to one coarse cell, at a quarter of the distance-transform work.
    """
    if factor == 1:
        return cost, frame
    h, w = cost.shape
    hc, wc = h // factor, w // factor
    blocks = cost[: hc * factor, : wc * factor].reshape(hc, factor, wc, factor)
    return blocks.max(axis=(1, 3)), GridFrame(frame.origin_xy.copy(), frame.resolution_m * factor, (hc, wc))


@dataclasses.dataclass
class Plan:
    xy: np.ndarray  # float64 [N,2] world waypoints from the robot to the goal
    reached_goal: bool
    expansions: int


class Smac2DPlanner:
    """Plans on a :class:`Costmap` in world coordinates."""

    def __init__(self, params: PlannerParams):
        self.params = params

    def plan(self, costmap: Costmap, start_xy, goal_xy, tolerance_m: float | None = None) -> Plan:
        """Plan on ``costmap`` as given (the caller builds it at the planning resolution).

        ``tolerance_m`` overrides the parameters' goal tolerance for this request.
        """
        p = self.params
        tol = p.tolerance_m if tolerance_m is None else tolerance_m
        cost, frame = costmap.cost, costmap.frame
        start_xy = np.asarray(start_xy, np.float64)
        goal_xy = np.asarray(goal_xy, np.float64)
        lo = frame.origin_xy
        hi = lo + np.array([frame.shape[1], frame.shape[0]]) * frame.resolution_m
        goal_in = np.clip(goal_xy, lo + 1e-6, hi - 1e-6)  # a goal beyond the window: its nearest point
        sx, sy = frame.to_cell(start_xy)
        gx, gy = frame.to_cell(goal_in)
        path = astar(
            cost,
            (int(sx), int(sy)),
            (int(gx), int(gy)),
            p.cost_travel_multiplier,
            tol / frame.resolution_m,
            p.max_iterations,
        )
        cells = np.array(path.cells)
        xy = frame.to_world(cells[:, 0], cells[:, 1])
        xy[0] = start_xy
        exact = path.reached_goal and bool(np.all(goal_in == goal_xy))
        if exact:
            xy[-1] = goal_xy
        return Plan(xy, exact, path.expansions)
