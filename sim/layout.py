"""World generation from a YAML world and a seed (paper section 3.3.2).

:func:`generate_layout` is pure numpy: the same config and seed give the same
layout bit for bit. A layout holds the terrain, every obstacle as primitive
visual parts plus a planar footprint, the patrol routes and a free-space grid
that goal and start sampling use (only the largest connected free region of
the goal area, so goals are reachable).
"""

from __future__ import annotations

import dataclasses
import math
from importlib import resources
from pathlib import Path

import numpy as np
from scipy import ndimage

from avsn.config import load_yaml
from avsn.errors import TooManyPedestrians
from avsn.limits import MAX_PEDESTRIANS
from avsn.sim import geometry2d as g2
from avsn.sim.config import ObstacleGroup, WorldConfig
from avsn.sim.terrain import Terrain, generate_terrain

WORLD_NAMES = ("inspection", "construction", "island")
FREE_GRID_RES_M = 0.1


class WorldGenerationError(RuntimeError):
    """The world's constraints could not be met for this seed (too dense, no free space)."""


@dataclasses.dataclass(frozen=True)
class Part:
    """One primitive visual: shape in {box, cylinder, sphere, capsule}; pose relative to the footprint."""

    shape: str
    dims: tuple[float, ...]  # box: half extents (3); cylinder/capsule: (radius, length); sphere: (radius,)
    pos: tuple[float, float, float]  # local to the obstacle origin (footprint center at ground)
    rpy: tuple[float, float, float]
    rgba: tuple[float, float, float, float]


@dataclasses.dataclass(frozen=True)
class Obstacle:
    kind: str
    x: float
    y: float
    yaw: float
    base_z: float  # ground height under the obstacle (lowest corner, slightly sunk)
    height: float
    footprint: tuple[float, ...]  # circle (x, y, r) or rect (x, y, hx, hy, yaw)
    parts: tuple[Part, ...]

    @property
    def is_circle(self) -> bool:
        return len(self.footprint) == 3


@dataclasses.dataclass(frozen=True)
class Layout:
    config: WorldConfig
    seed: int
    terrain: Terrain
    obstacles: tuple[Obstacle, ...]
    circles: np.ndarray  # [Mc,3] circular footprints (x, y, r)
    rects: np.ndarray  # [Mr,5] rectangular footprints (x, y, hx, hy, yaw); the first 4 are the boundary walls
    routes: tuple[np.ndarray, ...]  # each [K,2] closed patrol loop
    free_grid: np.ndarray  # bool [ny,nx] at FREE_GRID_RES_M: rover fits here and it is reachable
    free_origin: tuple[float, float]

    @property
    def goal_area_bounds(self) -> tuple[float, float, float, float]:
        gx, gy = self.config.goal_area_m
        return (-gx / 2, gx / 2, -gy / 2, gy / 2)


def world_path(name: str) -> Path:
    """Path of a built-in world YAML (``inspection``, ``construction``, ``island``) or a file path."""
    if name in WORLD_NAMES:
        return Path(str(resources.files("avsn.sim").joinpath("worlds", f"{name}.yaml")))
    path = Path(name)
    if not path.exists():
        raise FileNotFoundError(f"no world named {name!r}: expected one of {WORLD_NAMES} or a YAML path")
    return path


def check_world(cfg: WorldConfig, source: str = "<WorldConfig>") -> WorldConfig:
    """``cfg``, or :class:`~avsn.errors.TooManyPedestrians` (naming ``source``) when it has more
    pedestrians than the blocks hold."""
    if cfg.pedestrians.count > MAX_PEDESTRIANS:
        raise TooManyPedestrians(source, cfg.pedestrians.count)
    return cfg


def load_world(name: str) -> WorldConfig:
    """A built-in world by name or a world YAML file, checked against the blocks' limits."""
    path = world_path(name)
    return check_world(load_yaml(WorldConfig, path), str(path))


# ---------------------------------------------------------------- obstacle prefabs

_GREYS = ((0.62, 0.63, 0.65), (0.78, 0.78, 0.76), (0.50, 0.52, 0.55))
_PAINT = ((0.15, 0.35, 0.65), (0.70, 0.20, 0.15), (0.20, 0.50, 0.30), (0.85, 0.55, 0.10), (0.55, 0.55, 0.20))


def _rgba(c) -> tuple[float, float, float, float]:
    return (float(c[0]), float(c[1]), float(c[2]), 1.0)


def _pick(rng: np.random.Generator, palette):
    return palette[int(rng.integers(len(palette)))]


def _prefab(kind: str, size: float, height: float, rng: np.random.Generator):
    """(footprint half sizes or radius, parts) of one obstacle kind at local origin."""
    if kind == "tank":
        r = size / 2
        body = _rgba(_pick(rng, _GREYS))
        parts = [
            Part("cylinder", (r, height), (0, 0, height / 2), (0, 0, 0), body),
            Part("cylinder", (r * 1.02, 0.12), (0, 0, height * 0.55), (0, 0, 0), _rgba((0.35, 0.35, 0.38))),
            Part("sphere", (r * 0.25,), (0, 0, height), (0, 0, 0), body),
        ]
        return ("circle", r), parts
    if kind == "pipe":
        r = height / 2
        length = size
        col = _rgba(_pick(rng, ((0.75, 0.70, 0.20), (0.55, 0.55, 0.58), (0.60, 0.30, 0.15))))
        parts = [Part("cylinder", (r, length), (0, 0, r + 0.15), (0, math.pi / 2, 0), col)]
        for sx in (-0.35, 0.35):
            parts.append(
                Part(
                    "box",
                    (0.08, r + 0.1, (r + 0.15) / 2),
                    (sx * length, 0, (r + 0.15) / 2),
                    (0, 0, 0),
                    _rgba((0.3, 0.3, 0.3)),
                )
            )
        return ("rect", length / 2, r + 0.1), parts
    if kind == "container":
        hx, hy = size / 2, size * 0.2
        col = _rgba(_pick(rng, _PAINT))
        parts = [
            Part("box", (hx, hy, height / 2), (0, 0, height / 2), (0, 0, 0), col),
            Part(
                "box", (hx * 1.01, hy * 1.01, 0.05), (0, 0, height - 0.05), (0, 0, 0), _rgba((0.3, 0.3, 0.3))
            ),
        ]
        return ("rect", hx, hy), parts
    if kind == "rack":
        hx, hy = size / 2, 0.4
        post = _rgba((0.20, 0.30, 0.60))
        shelf = _rgba((0.85, 0.50, 0.10))
        parts = [
            Part(
                "box",
                (0.04, 0.04, height / 2),
                (sx * (hx - 0.04), sy * (hy - 0.04), height / 2),
                (0, 0, 0),
                post,
            )
            for sx in (-1, 1)
            for sy in (-1, 1)
        ]
        for k in range(3):
            z = 0.15 + k * (height - 0.2) / 2
            parts.append(Part("box", (hx, hy, 0.03), (0, 0, z), (0, 0, 0), shelf))
            parts.append(
                Part(
                    "box", (hx * 0.8, hy * 0.7, 0.12), (0, 0, z + 0.15), (0, 0, 0), _rgba(_pick(rng, _PAINT))
                )
            )
        return ("rect", hx, hy), parts
    if kind == "wall":
        hx, hy = size / 2, 0.12
        parts = [Part("box", (hx, hy, height / 2), (0, 0, height / 2), (0, 0, 0), _rgba(_pick(rng, _GREYS)))]
        return ("rect", hx, hy), parts
    if kind == "barrier":
        hx, hy = size / 2, 0.2
        red, white = _rgba((0.80, 0.15, 0.10)), _rgba((0.92, 0.92, 0.90))
        parts = [
            Part("box", (hx, hy, height * 0.3), (0, 0, height * 0.3), (0, 0, 0), red),
            Part("box", (hx, hy * 0.6, height * 0.2), (0, 0, height * 0.8), (0, 0, 0), white),
        ]
        return ("rect", hx, hy), parts
    if kind == "debris":
        hx, hy = size / 2, size * rng.uniform(0.3, 0.5)
        col = _rgba(_pick(rng, ((0.45, 0.40, 0.35), (0.55, 0.45, 0.30), (0.40, 0.40, 0.42))))
        tilt = float(rng.uniform(-0.25, 0.25))
        parts = [Part("box", (hx, hy, height / 2), (0, 0, height / 2), (tilt, 0, 0), col)]
        return ("rect", hx, hy + height * abs(math.sin(tilt)) / 2), parts
    if kind == "stack":
        hx, hy = size / 2, size * 0.4
        parts, z = [], 0.0
        n = max(1, round(height / 0.45))
        for _ in range(n):
            h = height / n
            col = _rgba(_pick(rng, ((0.70, 0.55, 0.35), (0.60, 0.45, 0.25), (0.80, 0.75, 0.60))))
            off = rng.uniform(-0.05, 0.05, 2)
            parts.append(
                Part("box", (hx - 0.05, hy - 0.05, h / 2), (off[0], off[1], z + h / 2), (0, 0, 0), col)
            )
            z += h
        return ("rect", hx, hy), parts
    if kind == "rock":
        # a sphere sunk into the ground: a dome of footprint radius r and the given height
        r = size / 2
        height = min(height, r * 1.6)
        radius = (r * r + height * height) / (2 * height)
        col = _rgba(_pick(rng, ((0.45, 0.43, 0.40), (0.52, 0.48, 0.42), (0.38, 0.37, 0.36))))
        parts = [Part("sphere", (radius,), (0, 0, height - radius), (0, 0, 0), col)]
        return ("circle", r), parts
    raise ValueError(f"unknown obstacle kind {kind!r}")


# ---------------------------------------------------------------- placement


def _place_group(group: ObstacleGroup, n: int, cfg: WorldConfig, terrain: Terrain, rng, circles, rects, out):
    sx, sy = cfg.size_m[0] / 2 - 1.0, cfg.size_m[1] / 2 - 1.0
    gx, gy = cfg.goal_area_m[0] / 2, cfg.goal_area_m[1] / 2
    gap = 0.9  # the rover (0.45 m) fits between any two obstacles
    placed = 0
    for _ in range(n * 60):
        if placed == n:
            break
        size = float(rng.uniform(*group.size_m))
        height = float(rng.uniform(*group.height_m))
        x, y = float(rng.uniform(-sx, sx)), float(rng.uniform(-sy, sy))
        yaw = (
            float(rng.integers(2)) * math.pi / 2
            if group.axis_aligned
            else float(rng.uniform(-math.pi, math.pi))
        )
        fp, parts = _prefab(group.kind, size, height, rng)
        if not group.inside_goal_area and abs(x) < gx and abs(y) < gy:
            continue
        if fp[0] == "circle":
            foot = np.array([x, y, fp[1]])
            extent = fp[1]
            d, _ = g2.point_distances(foot[None, :2], circles, rects)
            if d.size and (d[0] - fp[1]).min() < gap:
                continue
        else:
            foot = np.array([x, y, fp[1], fp[2], yaw])
            extent = math.hypot(fp[1], fp[2])
            if g2.rect_hits(foot, circles, rects, margin=gap):
                continue
        if abs(x) + extent > sx + 0.5 or abs(y) + extent > sy + 0.5:
            continue
        ring = np.linspace(0, 2 * math.pi, 9)[:-1]
        ground = terrain.height_at(x + extent * np.cos(ring), y + extent * np.sin(ring))
        base_z = float(min(ground.min(), terrain.height_at(x, y))) - 0.05
        out.append(
            Obstacle(group.kind, x, y, yaw, base_z, height, tuple(float(v) for v in foot), tuple(parts))
        )
        if fp[0] == "circle":
            circles = np.vstack([circles, foot[None]])
        else:
            rects = np.vstack([rects, foot[None]])
        placed += 1
    return circles, rects


def _boundary_walls(cfg: WorldConfig) -> np.ndarray:
    hx, hy, t = cfg.size_m[0] / 2, cfg.size_m[1] / 2, 0.15
    return np.array(
        [[0, hy, hx + t, t, 0], [0, -hy, hx + t, t, 0], [hx, 0, t, hy + t, 0], [-hx, 0, t, hy + t, 0]],
        dtype=np.float64,
    )


def _free_grid(cfg: WorldConfig, circles, rects, clearance: float):
    """Cells of the goal area whose center keeps ``clearance`` from every footprint, largest region only."""
    gx, gy = cfg.goal_area_m
    xs = np.arange(-gx / 2 + FREE_GRID_RES_M / 2, gx / 2, FREE_GRID_RES_M)
    ys = np.arange(-gy / 2 + FREE_GRID_RES_M / 2, gy / 2, FREE_GRID_RES_M)
    px, py = np.meshgrid(xs, ys)
    pts = np.stack([px.ravel(), py.ravel()], 1)
    nearest = np.full(len(pts), np.inf)
    for lo in range(0, len(pts), 2048):  # in chunks: [points, footprints] arrays stay small
        d, _ = g2.point_distances(pts[lo : lo + 2048], circles, rects)
        if d.size:
            nearest[lo : lo + 2048] = d.min(axis=1)
    free = (nearest >= clearance).reshape(px.shape)
    labels, n = ndimage.label(free)
    if n == 0:
        raise WorldGenerationError(f"world {cfg.name!r}: the goal area has no free space")
    sizes = ndimage.sum(free, labels, index=np.arange(1, n + 1))
    largest = labels == (1 + int(np.argmax(sizes)))
    return largest, (float(xs[0]), float(ys[0]))


def sample_free(layout: Layout, rng: np.random.Generator, n: int = 1) -> np.ndarray:
    """``n`` points [n,2] uniformly from the free, connected part of the goal area."""
    cells = np.argwhere(layout.free_grid)
    pick = cells[rng.integers(len(cells), size=n)]
    jitter = rng.uniform(-0.5, 0.5, size=(n, 2)) * FREE_GRID_RES_M * 0.9
    return (
        np.stack(
            [
                layout.free_origin[0] + pick[:, 1] * FREE_GRID_RES_M,
                layout.free_origin[1] + pick[:, 0] * FREE_GRID_RES_M,
            ],
            axis=1,
        )
        + jitter
    )


def _is_free(layout_grid, origin, xy) -> bool:
    i = round((xy[0] - origin[0]) / FREE_GRID_RES_M)
    j = round((xy[1] - origin[1]) / FREE_GRID_RES_M)
    return 0 <= j < layout_grid.shape[0] and 0 <= i < layout_grid.shape[1] and bool(layout_grid[j, i])


def _routes(cfg: WorldConfig, circles, rects, free, origin, rng) -> tuple[np.ndarray, ...]:
    """One closed patrol loop per route; every leg is a straight, obstacle-free segment.

    Waypoints are drawn one after the other (each leg clear of obstacles); when
    the closing leg is blocked the route walks back the way it came.
    """
    ped = cfg.pedestrians
    clearance = ped.radius_m + 0.35
    gx, gy = cfg.goal_area_m[0] / 2 - 1.0, cfg.goal_area_m[1] / 2 - 1.0

    def candidate(k: int, base: float) -> np.ndarray:
        if ped.route_style == "cross":
            # alternate sides of the goal-area center, so each leg crosses the middle
            ang = (
                base + k * math.pi + (k // 2) * 2 * math.pi / ped.waypoints_per_route + rng.uniform(-0.5, 0.5)
            )
            rad = rng.uniform(0.45, 0.95)
            return np.array([rad * gx * math.cos(ang), rad * gy * math.sin(ang)])
        return np.array([rng.uniform(-gx, gx), rng.uniform(-gy, gy)])

    routes = []
    for r in range(ped.routes):
        route = None
        for _attempt in range(200):
            base = rng.uniform(-math.pi, math.pi)
            pts = [candidate(0, base)]
            if not _is_free(free, origin, pts[0]):
                continue
            for k in range(1, ped.waypoints_per_route):
                for _ in range(60):
                    p = candidate(k, base)
                    if (
                        np.linalg.norm(p - pts[-1]) >= 3.0
                        and _is_free(free, origin, p)
                        and g2.segment_clear(pts[-1], p, circles, rects, clearance)
                    ):
                        pts.append(p)
                        break
                else:
                    break
            if len(pts) < ped.waypoints_per_route:
                continue
            if g2.segment_clear(pts[-1], pts[0], circles, rects, clearance):
                route = np.array(pts)
            else:
                route = np.array(pts + pts[-2:0:-1])
            break
        if route is None:
            raise WorldGenerationError(
                f"world {cfg.name!r}: no obstacle-free patrol route {r} found; lower the obstacle density"
            )
        routes.append(route)
    return tuple(routes)


def generate_layout(cfg: WorldConfig, seed: int) -> Layout:
    """Terrain, obstacles, patrol routes and free space of world ``cfg`` for ``seed``."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5EED]))
    terrain = generate_terrain(cfg.terrain, cfg.size_m, rng)
    circles = np.zeros((0, 3))
    rects = _boundary_walls(cfg)
    obstacles: list[Obstacle] = []
    for group in cfg.obstacles:
        n = round(group.count * cfg.curriculum.density_scale)
        circles, rects = _place_group(group, n, cfg, terrain, rng, circles, rects, obstacles)
    free, origin = _free_grid(cfg, circles, rects, clearance=0.45)
    routes = _routes(cfg, circles, rects, free, origin, rng)
    return Layout(cfg, int(seed), terrain, tuple(obstacles), circles, rects, routes, free, origin)
