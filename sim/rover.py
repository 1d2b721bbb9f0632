"""The Leo-Rover-like skid-steer rover: kinematic on terrain (paper section 3.3.2).

Velocity commands pass through acceleration limits at the physics rate; the
planar pose integrates the unicycle model; height, roll and pitch come from the
terrain under the four wheels, so the rover pitches and rolls on slopes. Motion
into an obstacle footprint is refused (the rover stops against it, or turns in
place if only the translation collides). No rigid-body dynamics: see
docs/sim.md for why (throughput, determinism, no wheel tuning).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from avsn.sim import geometry2d as g2
from avsn.sim.config import RoverConfig
from avsn.sim.terrain import Terrain

CHECK_SPACING_M = 0.035  # collision is checked at least every 3.5 cm of travel


def wrap_angle(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclasses.dataclass
class RoverState:
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    z: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0
    linear: float = 0.0  # achieved m/s (wheel odometry)
    angular: float = 0.0  # achieved rad/s
    cmd_linear: float = 0.0  # after acceleration limits
    cmd_angular: float = 0.0
    blocked: bool = False  # motion refused by an obstacle during the last step

    def footprint(self, cfg: RoverConfig) -> np.ndarray:
        return np.array([self.x, self.y, cfg.length_m / 2, cfg.width_m / 2, self.yaw])


def _approach(value: float, target: float, max_delta: float) -> float:
    return value + min(max(target - value, -max_delta), max_delta)


class Rover:
    def __init__(self, cfg: RoverConfig, terrain: Terrain, circles: np.ndarray, rects: np.ndarray):
        self.cfg = cfg
        self.terrain = terrain
        self.circles = circles
        self.rects = rects
        self.radii = g2.bounding_radii(circles, rects)
        self.reach_m = math.hypot(cfg.length_m, cfg.width_m) / 2
        self.state = RoverState()
        self._near = (circles, rects)

    def collides(self, x: float, y: float, yaw: float, candidates=None) -> bool:
        fp = np.array([x, y, self.cfg.length_m / 2, self.cfg.width_m / 2, yaw])
        circles, rects = candidates if candidates is not None else (self.circles, self.rects)
        return g2.rect_hits(fp, circles, rects)

    def place(self, x: float, y: float, yaw: float) -> None:
        self.state = RoverState(x=x, y=y, yaw=wrap_angle(yaw))
        self._settle()

    def _settle(self) -> None:
        """Height, roll and pitch from the terrain under the wheel contacts."""
        s, c = self.state, self.cfg
        hx, hy = c.wheelbase_m / 2, c.width_m / 2 - 0.03
        cy, sy = math.cos(s.yaw), math.sin(s.yaw)
        lx = np.array([hx, hx, -hx, -hx])
        ly = np.array([hy, -hy, hy, -hy])
        h = self.terrain.height_at(s.x + lx * cy - ly * sy, s.y + lx * sy + ly * cy)
        front, rear = (h[0] + h[1]) / 2, (h[2] + h[3]) / 2
        left, right = (h[0] + h[2]) / 2, (h[1] + h[3]) / 2
        s.pitch = math.atan2(rear - front, 2 * hx)  # REP-103: positive pitch = nose down
        s.roll = math.atan2(left - right, 2 * hy)  # positive roll = left side up
        s.z = float(h.mean())

    def step(self, linear_cmd: float, angular_cmd: float, duration_s: float, physics_hz: float) -> None:
        """Advance ``duration_s`` under the command, in physics sub-steps."""
        c, s = self.cfg, self.state
        linear_cmd = min(max(linear_cmd, c.min_linear_mps), c.max_linear_mps)
        angular_cmd = min(max(angular_cmd, -c.max_angular_radps), c.max_angular_radps)
        n = max(1, round(duration_s * physics_hz))
        dt = duration_s / n
        x0, y0, yaw0 = s.x, s.y, s.yaw
        x, y, yaw = s.x, s.y, s.yaw
        # only footprints within reach of this step's travel can be hit
        travel = (abs(s.cmd_linear) + c.max_linear_accel_mps2 * duration_s) * duration_s + 0.05
        near = g2.near([x0, y0], self.reach_m + travel, self.circles, self.rects, self.radii)
        check = bool(len(near[0]) or len(near[1]))
        travelled = 0.0
        s.blocked = False
        for k in range(n):
            s.cmd_linear = _approach(s.cmd_linear, linear_cmd, c.max_linear_accel_mps2 * dt)
            s.cmd_angular = _approach(s.cmd_angular, angular_cmd, c.max_angular_accel_radps2 * dt)
            if s.blocked:
                continue
            mid = yaw + 0.5 * s.cmd_angular * dt
            x += s.cmd_linear * math.cos(mid) * dt
            y += s.cmd_linear * math.sin(mid) * dt
            yaw += s.cmd_angular * dt
            travelled += (abs(s.cmd_linear) + abs(s.cmd_angular) * 0.32) * dt
            if check and (travelled >= CHECK_SPACING_M or k == n - 1):
                travelled = 0.0
                if self.collides(x, y, yaw, near):
                    s.blocked = True
                    if not self.collides(s.x, s.y, yaw, near):  # turning in place is still possible
                        x, y = s.x, s.y
                        s.yaw = yaw
                    else:
                        x, y, yaw = s.x, s.y, s.yaw
                    s.cmd_linear = 0.0
                    continue
                s.x, s.y, s.yaw = x, y, yaw
            elif not check:
                s.x, s.y, s.yaw = x, y, yaw
        s.yaw = wrap_angle(s.yaw)
        # wheel odometry: what the body achieved over the step
        fwd = (s.x - x0) * math.cos(yaw0) + (s.y - y0) * math.sin(yaw0)
        s.linear = fwd / duration_s
        s.angular = wrap_angle(s.yaw - yaw0) / duration_s
        self._settle()
