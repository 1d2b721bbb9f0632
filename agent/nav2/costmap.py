"""Costmaps of the Nav2-like baseline: LiDAR marking and ray-traced clearing, Nav2's inflation.

- :func:`bresenham` (reference, one segment) and :func:`ray_cells` (all beams at once) are the
  same integer line: Bresenham's major-axis stepping, ties rounded down as the error-term form does.
- :class:`RollingObstacleGrid` is the obstacle layer of a rolling window around the robot: each
  scan first clears every cell a beam passes through (to the hit, or to max range for a miss),
  then marks the hit cells lethal, as Nav2's ObstacleLayer does (clearing before marking).
- :func:`inflation_cost` is Nav2's inflation formula: 254 on an obstacle, 253 within the inscribed
  radius, ``252 * exp(-cost_scaling_factor * (d - inscribed_radius))`` up to the inflation radius,
  0 beyond; :func:`inflate` applies it over a grid with a Euclidean distance transform.
- :class:`Costmap` is an inflated grid with its frame (origin, resolution) and footprint checks.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import ndimage

from .params import CostmapParams

FREE = 0
INSCRIBED = 253
LETHAL = 254
MAX_NON_OBSTACLE = 252  # INSCRIBED - 1: the scale of the exponential decay


def inscribed_radius(params: CostmapParams) -> float:
    return min(params.footprint_length_m, params.footprint_width_m) / 2


def inflation_cost(dist_m, inscribed_m: float, inflation_m: float, scaling: float) -> np.ndarray:
    """Nav2's InflationLayer::computeCost for distances ``dist_m`` (m) to the nearest obstacle cell."""
    d = np.asarray(dist_m, dtype=np.float64)
    decay = MAX_NON_OBSTACLE * np.exp(-scaling * (d - inscribed_m))
    cost = np.where(d <= inflation_m, np.floor(decay), FREE)
    cost = np.where(d <= inscribed_m, INSCRIBED, cost)
    cost = np.where(d <= 0.0, LETHAL, cost)
    return cost.astype(np.uint8)


def inflate(obstacles: np.ndarray, resolution_m: float, params: CostmapParams) -> np.ndarray:
    """Inflated costs uint8 [H,W] of a grid whose lethal cells are ``obstacles == LETHAL``."""
    lethal = obstacles >= LETHAL
    if not lethal.any():
        return np.zeros(obstacles.shape, np.uint8)
    dist_cells = ndimage.distance_transform_edt(~lethal)
    return inflation_cost(
        dist_cells * resolution_m,
        inscribed_radius(params),
        params.inflation_radius_m,
        params.cost_scaling_factor,
    )


def bresenham(x0: int, y0: int, x1: int, y1: int) -> list[tuple[int, int]]:
    """Cells (x, y) of the segment from (x0, y0) to (x1, y1), both ends included (error-term form)."""
    dx, dy = abs(x1 - x0), abs(y1 - y0)
    sx, sy = (1 if x1 >= x0 else -1), (1 if y1 >= y0 else -1)
    swap = dy > dx  # step along the major axis
    if swap:
        dx, dy = dy, dx
    cells = []
    err = 2 * dy - dx
    b = 0  # steps along the minor axis
    for a in range(dx + 1):  # steps along the major axis
        cells.append((x0 + sx * b, y0 + sy * a) if swap else (x0 + sx * a, y0 + sy * b))
        if err > 0:
            b += 1
            err -= 2 * dx
        err += 2 * dy
    return cells


def ray_cells(x0: int, y0: int, x1: np.ndarray, y1: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All cells of the segments from one start (x0, y0) to each end (x1[k], y1[k]), vectorized.

    Returns (xs, ys, ray) flat int arrays: cell coordinates and the index of the ray they belong to,
    the same cells :func:`bresenham` gives for each segment.
    """
    x1 = np.asarray(x1, dtype=np.int64)
    y1 = np.asarray(y1, dtype=np.int64)
    dx, dy = x1 - x0, y1 - y0
    adx, ady = np.abs(dx), np.abs(dy)
    major = np.maximum(adx, ady)
    minor = np.minimum(adx, ady)
    n = major + 1
    ray = np.repeat(np.arange(len(x1)), n)
    start = np.repeat(np.cumsum(n) - n, n)
    i = np.arange(int(n.sum())) - start  # step along the major axis
    m = np.maximum(major, 1)[ray]
    # Bresenham's minor coordinate: round(i * minor / major), ties down (strict error test)
    j = (2 * i * minor[ray] + m - 1) // (2 * m)
    x_major = (adx >= ady)[ray]
    sx, sy = np.sign(dx)[ray], np.sign(dy)[ray]
    xs = x0 + sx * np.where(x_major, i, j)
    ys = y0 + sy * np.where(x_major, j, i)
    return xs, ys, ray


def beam_endpoints(pose: np.ndarray, ranges_m: np.ndarray) -> np.ndarray:
    """World (x, y) [B,2] of each beam's end; beam k at -pi + k 2pi/B in the (tilted) robot frame."""
    x, y, _, roll, pitch, yaw = (float(v) for v in pose)
    beams = len(ranges_m)
    ang = -math.pi + np.arange(beams) * (2 * math.pi / beams)
    cr, sr, cp, sp, cy, sy = (
        math.cos(roll),
        math.sin(roll),
        math.cos(pitch),
        math.sin(pitch),
        math.cos(yaw),
        math.sin(yaw),
    )
    # first two rows of Rz(yaw) Ry(pitch) Rx(roll) applied to (cos a, sin a, 0) * r
    r00, r01 = cy * cp, cy * sp * sr - sy * cr
    r10, r11 = sy * cp, sy * sp * sr + cy * cr
    bx, by = np.cos(ang) * ranges_m, np.sin(ang) * ranges_m
    return np.stack([x + r00 * bx + r01 * by, y + r10 * bx + r11 * by], axis=1)


@dataclasses.dataclass
class GridFrame:
    """Cell (row, col) = (iy, ix) covers [origin + i*res, origin + (i+1)*res) on each axis."""

    origin_xy: np.ndarray  # float64 [2]: world position of the corner of cell (0, 0)
    resolution_m: float
    shape: tuple[int, int]  # (rows, cols)

    def to_cell(self, xy) -> tuple[np.ndarray, np.ndarray]:
        xy = np.asarray(xy, dtype=np.float64)
        ix = np.floor((xy[..., 0] - self.origin_xy[0]) / self.resolution_m).astype(np.int64)
        iy = np.floor((xy[..., 1] - self.origin_xy[1]) / self.resolution_m).astype(np.int64)
        return ix, iy

    def to_world(self, ix, iy) -> np.ndarray:
        ix, iy = np.asarray(ix), np.asarray(iy)
        return np.stack(
            [
                self.origin_xy[0] + (ix + 0.5) * self.resolution_m,
                self.origin_xy[1] + (iy + 0.5) * self.resolution_m,
            ],
            axis=-1,
        )

    def inside(self, ix, iy) -> np.ndarray:
        return (ix >= 0) & (iy >= 0) & (ix < self.shape[1]) & (iy < self.shape[0])


class RollingObstacleGrid:
    """Obstacle layer over a square window that follows the robot; cells FREE (or unknown) or LETHAL."""

    def __init__(self, params: CostmapParams):
        self.params = params
        self.n = round(params.global_size_m / params.resolution_m)
        self.data = np.zeros((self.n, self.n), np.uint8)
        self.frame: GridFrame | None = None

    def reset(self) -> None:
        self.data[:] = FREE
        self.frame = None

    def _center_on(self, xy: np.ndarray) -> None:
        res = self.params.resolution_m
        half = self.n * res / 2
        origin = np.floor((np.asarray(xy, np.float64) - half) / res) * res
        if self.frame is None:
            self.frame = GridFrame(origin, res, (self.n, self.n))
            return
        shift = np.round((origin - self.frame.origin_xy) / res).astype(int)  # cells, (x, y)
        moved = np.zeros_like(self.data)
        sx, sy = int(shift[0]), int(shift[1])
        if abs(sx) < self.n and abs(sy) < self.n:
            src = self.data[max(sy, 0) : self.n + min(sy, 0), max(sx, 0) : self.n + min(sx, 0)]
            moved[max(-sy, 0) : self.n + min(-sy, 0), max(-sx, 0) : self.n + min(-sx, 0)] = src
        self.data = moved
        self.frame = GridFrame(self.frame.origin_xy + shift * res, res, (self.n, self.n))

    def update(self, pose: np.ndarray, ranges_m: np.ndarray) -> None:
        """Clear along every beam, then mark every return (Nav2 ObstacleLayer order)."""
        p = self.params
        xy = np.asarray(pose[:2], np.float64)
        if self.frame is None:
            self._center_on(xy)
        else:
            center = self.frame.origin_xy + self.n * p.resolution_m / 2
            if np.abs(xy - center).max() > p.recenter_m:
                self._center_on(xy)
        ranges = np.asarray(ranges_m, dtype=np.float64)
        hit = ranges < min(p.lidar_max_range_m, p.obstacle_max_range_m)
        clear_r = np.minimum(np.where(hit, ranges, p.raytrace_max_range_m), p.raytrace_max_range_m)
        ends = beam_endpoints(pose, clear_r)
        f = self.frame
        x0, y0 = f.to_cell(xy)
        x1, y1 = f.to_cell(ends)
        xs, ys, ray = ray_cells(int(x0), int(y0), x1, y1)
        # a hit ray's last cell is the obstacle: clear the cells before it
        last = np.r_[ray[1:] != ray[:-1], True]
        keep = ~(last & hit[ray]) & f.inside(xs, ys)
        self.data[ys[keep], xs[keep]] = FREE
        mx, my = x1[hit], y1[hit]
        ok = f.inside(mx, my)
        self.data[my[ok], mx[ok]] = LETHAL

    def window(self, center_xy, size_m: float) -> tuple[np.ndarray, GridFrame]:
        """A copy of the square sub-grid of side ``size_m`` around ``center_xy`` (outside: FREE)."""
        f = self.frame
        k = round(size_m / f.resolution_m)
        ix, iy = f.to_cell(np.asarray(center_xy, np.float64))
        x0, y0 = int(ix) - k // 2, int(iy) - k // 2
        out = np.zeros((k, k), np.uint8)
        sx0, sy0 = max(x0, 0), max(y0, 0)
        sx1, sy1 = min(x0 + k, self.n), min(y0 + k, self.n)
        if sx1 > sx0 and sy1 > sy0:
            out[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0] = self.data[sy0:sy1, sx0:sx1]
        origin = f.origin_xy + np.array([x0, y0]) * f.resolution_m
        return out, GridFrame(origin, f.resolution_m, (k, k))


class Costmap:
    """Inflated costs uint8 [H,W] in a :class:`GridFrame`, with footprint queries."""

    def __init__(self, cost: np.ndarray, frame: GridFrame, params: CostmapParams):
        self.cost = cost
        self.frame = frame
        self.params = params
        res = frame.resolution_m / 2
        hl, hw = params.footprint_length_m / 2, params.footprint_width_m / 2
        # footprint outline and centre, sampled at half a cell
        nx, ny = max(2, math.ceil(2 * hl / res)), max(2, math.ceil(2 * hw / res))
        xs, ys = np.linspace(-hl, hl, nx), np.linspace(-hw, hw, ny)
        self._outline = np.concatenate(
            [
                np.stack([xs, np.full(nx, hw)], 1),
                np.stack([xs, np.full(nx, -hw)], 1),
                np.stack([np.full(ny, hl), ys], 1),
                np.stack([np.full(ny, -hl), ys], 1),
                [[0.0, 0.0]],
            ]
        )

    @classmethod
    def from_obstacles(cls, obstacles: np.ndarray, frame: GridFrame, params: CostmapParams) -> Costmap:
        return cls(inflate(obstacles, frame.resolution_m, params), frame, params)

    def cost_at(self, xy) -> np.ndarray:
        """Cost at world points [...,2]; outside the map reads FREE (unknown, allowed)."""
        ix, iy = self.frame.to_cell(xy)
        ok = self.frame.inside(ix, iy)
        out = np.zeros(ix.shape, np.uint8)
        out[ok] = self.cost[iy[ok], ix[ok]]
        return out

    def footprint_cost(self, poses: np.ndarray) -> np.ndarray:
        """Max cost under the footprint outline (and centre) for poses [N,3] (x, y, yaw)."""
        poses = np.atleast_2d(np.asarray(poses, np.float64))
        c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
        px = poses[:, :1] + c * self._outline[:, 0] - s * self._outline[:, 1]
        py = poses[:, 1:2] + s * self._outline[:, 0] + c * self._outline[:, 1]
        return self.cost_at(np.stack([px, py], -1)).max(axis=1)

    def in_collision(self, poses: np.ndarray) -> np.ndarray:
        """Lethal under the outline, or an obstacle within the inscribed circle (centre cost)."""
        poses = np.atleast_2d(np.asarray(poses, np.float64))
        return (self.footprint_cost(poses) >= LETHAL) | (self.cost_at(poses[:, :2]) >= INSCRIBED)

    def distance_to_obstacle_m(self, xy) -> float:
        """Nav2 RPP's inverse of the inflation formula at a point (for cost-regulated speed)."""
        cost = float(self.cost_at(np.asarray(xy, np.float64)))
        r_i = inscribed_radius(self.params)
        if cost >= INSCRIBED:
            return r_i if cost == INSCRIBED else 0.0
        if cost <= FREE:
            return math.inf  # no obstacle within the inflation radius
        return r_i - math.log(cost / MAX_NON_OBSTACLE) / self.params.cost_scaling_factor
