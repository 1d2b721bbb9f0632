"""Scripted pedestrians: patrol waypoints with a social-force model (paper section 3.3.2).

Each pedestrian walks its own closed patrol route at its preferred speed
(drawn per person and seed from the world's range), pushed away from other
pedestrians and obstacles (Helbing & Molnar's social force, exponential
repulsion). By default they do not yield to the robot (the paper's scripted
actors); ``react_to_robot`` adds a repulsion from it. A hard projection keeps
every body outside every obstacle footprint.
"""

from __future__ import annotations

import numpy as np

from avsn.sim import geometry2d as g2
from avsn.sim.config import PedestrianConfig

RELAXATION_S = 0.5
PED_A, PED_B = 2.0, 0.35  # m/s^2, m: pedestrian-pedestrian repulsion
OBS_A, OBS_B = 6.0, 0.18  # obstacle repulsion
ROBOT_A, ROBOT_B = 4.0, 0.4
WAYPOINT_REACHED_M = 0.5
MAX_SPEED_FACTOR = 1.3
OBSTACLE_REACH_M = 2.0  # obstacle forces beyond this are below 1e-3 m/s^2
REFRESH_M = 0.5  # the set of nearby obstacles is refreshed after this much walking


class Pedestrians:
    def __init__(self, cfg: PedestrianConfig, routes, circles: np.ndarray, rects: np.ndarray):
        self.cfg = cfg
        self.routes = [np.asarray(r, dtype=np.float64) for r in routes]
        self.circles, self.rects = circles, rects
        self.radii = g2.bounding_radii(circles, rects)
        self._near = (circles, rects)
        self._near_at = None
        n = len(self.routes)
        self.pos = np.zeros((n, 2))
        self.vel = np.zeros((n, 2))
        self.speed = np.full(n, 1.1)
        self.target = np.zeros(n, dtype=int)

    @property
    def count(self) -> int:
        return len(self.routes)

    def reset(self, rng: np.random.Generator) -> None:
        """Start each pedestrian at a random point of its route, heading to the next waypoint."""
        for i, route in enumerate(self.routes):
            k = int(rng.integers(len(route)))
            a, b = route[k], route[(k + 1) % len(route)]
            self.pos[i] = a + rng.uniform(0, 1) * (b - a)
            self.target[i] = (k + 1) % len(route)
        self.speed = rng.uniform(*self.cfg.speed_mps, size=self.count)
        self.vel[:] = 0.0
        self._near_at = None

    def _nearby_obstacles(self):
        if self._near_at is None or np.abs(self.pos - self._near_at).max() > REFRESH_M:
            reach = OBSTACLE_REACH_M + REFRESH_M
            self._near = g2.near(self.pos, reach, self.circles, self.rects, self.radii)
            self._near_at = self.pos.copy()
        return self._near

    def step(self, dt: float, robot_xy: np.ndarray | None = None, robot_radius_m: float = 0.32) -> None:
        if self.count == 0:
            return
        r = self.cfg.radius_m
        goals = np.array([route[t] for route, t in zip(self.routes, self.target, strict=True)])
        to_goal = goals - self.pos
        dist = np.linalg.norm(to_goal, axis=1)
        reached = dist < WAYPOINT_REACHED_M
        for i in np.flatnonzero(reached):
            self.target[i] = (self.target[i] + 1) % len(self.routes[i])
        if reached.any():
            goals = np.array([route[t] for route, t in zip(self.routes, self.target, strict=True)])
            to_goal = goals - self.pos
            dist = np.linalg.norm(to_goal, axis=1)
        desired = to_goal / np.maximum(dist, 1e-9)[:, None] * self.speed[:, None]
        force = (desired - self.vel) / RELAXATION_S
        # other pedestrians
        delta = self.pos[:, None, :] - self.pos[None, :, :]
        d = np.linalg.norm(delta, axis=-1)
        np.fill_diagonal(d, np.inf)
        push = PED_A * np.exp((2 * r - d) / PED_B)
        force += (
            push[..., None] * delta / np.where(np.isfinite(d), np.maximum(d, 1e-9), 1.0)[..., None]
        ).sum(1)
        # obstacles
        circles, rects = self._nearby_obstacles()
        od, on = g2.point_distances(self.pos, circles, rects)
        if od.size:
            force += ((OBS_A * np.exp((r - od) / OBS_B))[..., None] * on).sum(1)
        if self.cfg.react_to_robot and robot_xy is not None:
            rd = self.pos - np.asarray(robot_xy)[None]
            rn = np.linalg.norm(rd, axis=1)
            force += (
                (ROBOT_A * np.exp((r + robot_radius_m - rn) / ROBOT_B))[:, None]
                * rd
                / np.maximum(rn, 1e-9)[:, None]
            )
        self.vel += force * dt
        sp = np.linalg.norm(self.vel, axis=1)
        cap = MAX_SPEED_FACTOR * self.speed
        self.vel *= np.minimum(1.0, cap / np.maximum(sp, 1e-9))[:, None]
        self.pos += self.vel * dt
        self._project_out()

    def _project_out(self) -> None:
        """Push any body that overlaps an obstacle back onto its surface (no tunnelling)."""
        r = self.cfg.radius_m
        circles, rects = self._nearby_obstacles()
        if not (len(circles) or len(rects)):
            return
        for _ in range(3):
            od, on = g2.point_distances(self.pos, circles, rects)
            if not od.size:
                return
            pen = np.minimum(od - r, 0.0)
            if not (pen < 0).any():
                return
            self.pos -= (pen[..., None] * on).sum(1)
