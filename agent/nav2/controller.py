"""A Regulated-Pure-Pursuit-like path follower (Nav2's RPP, documented defaults; paper 3.6).

Each control step: prune the path to what lies ahead of the closest point to the robot, take the
carrot at ``lookahead_dist`` on the path (interpolated on the lookahead circle), and

- rotate in place toward it at ``rotate_to_heading_angular_vel`` (angular acceleration limited)
  when its bearing exceeds ``rotate_to_heading_min_angle`` (forward-only variant);
- otherwise follow the pure-pursuit arc, curvature ``2 y / L^2``, at ``desired_linear_vel``
  regulated down on tight curvature (radius below ``regulated_linear_scaling_min_radius``), near
  obstacles (inverted inflation cost within ``cost_scaling_dist``) and on the approach to the goal,
  with the floors of ``regulated_linear_scaling_min_speed`` and ``min_approach_linear_velocity``;
- with ``allow_reversing`` (the "w/ reverse" variant) a carrot behind the robot is followed
  backwards instead of turning around first (hysteresis between the enter and exit angles).

Before a command is returned its arc is projected forward (up to the carrot, at most
``max_allowed_time_to_collision_up_to_carrot`` seconds) and checked against the footprint on the
local costmap; a lethal footprint raises :class:`CollisionImminent`, as RPP fails the controller.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .costmap import Costmap
from .params import ControllerParams


class ControllerError(RuntimeError):
    pass


class CollisionImminent(ControllerError):
    pass


@dataclasses.dataclass
class Control:
    linear_mps: float
    angular_radps: float
    mode: str  # "track", "reverse", "rotate"
    carrot_xy: np.ndarray  # robot frame
    remaining_m: float  # path length left from the closest point


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def to_robot_frame(xy: np.ndarray, pose_xyyaw) -> np.ndarray:
    x, y, yaw = pose_xyyaw
    c, s = math.cos(yaw), math.sin(yaw)
    d = np.asarray(xy, np.float64) - (x, y)
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)


def lookahead_point(path_r: np.ndarray, dist: float) -> np.ndarray:
    """First point of the path (robot frame) at ``dist`` from the robot, interpolated on the circle."""
    r = np.hypot(path_r[:, 0], path_r[:, 1])
    beyond = np.nonzero(r >= dist)[0]
    if len(beyond) == 0:
        return path_r[-1].copy()
    k = int(beyond[0])
    if k == 0:
        return path_r[0].copy()
    # circle-segment intersection between points k-1 (inside) and k (outside)
    p, q = path_r[k - 1], path_r[k]
    d = q - p
    a, b, c = d @ d, 2 * p @ d, p @ p - dist * dist
    t = (-b + math.sqrt(max(b * b - 4 * a * c, 0.0))) / (2 * a) if a > 0 else 0.0
    return p + min(max(t, 0.0), 1.0) * d


class RegulatedPurePursuit:
    def __init__(self, params: ControllerParams):
        self.p = params
        self.reset()

    def reset(self) -> None:
        self.reversing = False
        self.angular = 0.0  # last commanded angular velocity (rotate-to-heading acceleration limit)

    def prune(self, path_xy: np.ndarray, pose_xyyaw) -> tuple[np.ndarray, float]:
        """The path from its point closest to the robot on, and that remainder's length."""
        d = np.hypot(path_xy[:, 0] - pose_xyyaw[0], path_xy[:, 1] - pose_xyyaw[1])
        k = int(np.argmin(d))
        rest = path_xy[k:]
        seg = np.hypot(*np.diff(rest, axis=0).T).sum() if len(rest) > 1 else 0.0
        return rest, float(seg + d[k])

    def compute(self, pose_xyyaw, path_xy: np.ndarray, costmap: Costmap | None) -> Control:
        p = self.p
        dt = 1.0 / p.control_hz
        rest, remaining = self.prune(np.asarray(path_xy, np.float64), pose_xyyaw)
        path_r = to_robot_frame(rest, pose_xyyaw)
        carrot = lookahead_point(path_r, p.lookahead_dist)
        bearing = math.atan2(carrot[1], carrot[0])
        if p.allow_reversing:
            if not self.reversing and abs(bearing) > p.reverse_enter_angle:
                self.reversing = True
            elif self.reversing and abs(bearing) < p.reverse_exit_angle:
                self.reversing = False
        else:
            self.reversing = False
        if not p.allow_reversing and p.use_rotate_to_heading and abs(bearing) > p.rotate_to_heading_min_angle:
            w = math.copysign(p.rotate_to_heading_angular_vel, bearing)
            w = min(max(w, self.angular - p.max_angular_accel * dt), self.angular + p.max_angular_accel * dt)
            self._check(pose_xyyaw, 0.0, w, abs(bearing) / max(abs(w), 1e-3), costmap)
            self.angular = w
            return Control(0.0, w, "rotate", carrot, remaining)
        l2 = float(carrot @ carrot)
        curvature = 2.0 * carrot[1] / l2 if l2 > 1e-9 else 0.0
        v = self._regulated_speed(curvature, remaining, pose_xyyaw, costmap)
        sign = -1.0 if self.reversing else 1.0
        v *= sign
        w = v * curvature
        carrot_dist = math.sqrt(l2)
        self._check(pose_xyyaw, v, w, carrot_dist / max(abs(v), 1e-3), costmap)
        self.angular = w
        return Control(v, w, "reverse" if self.reversing else "track", carrot, remaining)

    def _regulated_speed(self, curvature: float, remaining: float, pose_xyyaw, costmap) -> float:
        p = self.p
        v_curv = v_cost = p.desired_linear_vel
        if p.use_regulated_linear_velocity_scaling and abs(curvature) > 1e-9:
            radius = 1.0 / abs(curvature)
            if radius < p.regulated_linear_scaling_min_radius:
                v_curv = p.desired_linear_vel * radius / p.regulated_linear_scaling_min_radius
        if p.use_cost_regulated_linear_velocity_scaling and costmap is not None:
            d_obs = costmap.distance_to_obstacle_m(np.asarray(pose_xyyaw[:2]))
            if d_obs < p.cost_scaling_dist:
                v_cost = p.desired_linear_vel * p.cost_scaling_gain * d_obs / p.cost_scaling_dist
        v = max(min(v_curv, v_cost), p.regulated_linear_scaling_min_speed)
        if remaining < p.approach_velocity_scaling_dist:
            v_app = max(v * remaining / p.approach_velocity_scaling_dist, p.min_approach_linear_velocity)
            v = min(v, v_app)
        return min(max(v, 0.0), p.desired_linear_vel)

    def _check(self, pose_xyyaw, v: float, w: float, horizon_s: float, costmap: Costmap | None) -> None:
        """Project the arc of (v, w) forward and refuse it if the footprint meets a lethal cell."""
        p = self.p
        if not p.use_collision_detection or costmap is None:
            return
        horizon = min(horizon_s, p.max_allowed_time_to_collision_up_to_carrot)
        res = costmap.frame.resolution_m
        # steps of one cell of travel (or of rotation at the footprint's corner)
        step = res / max(abs(v), abs(w) * 0.31, 1e-3)
        n = max(1, int(horizon / step))
        t = np.arange(1, n + 1) * step  # the arc ahead; the current pose is not re-checked
        x0, y0, yaw0 = pose_xyyaw
        yaw = yaw0 + w * t
        if abs(w) > 1e-6:
            x = x0 + v / w * (np.sin(yaw) - math.sin(yaw0))
            y = y0 - v / w * (np.cos(yaw) - math.cos(yaw0))
        else:
            x = x0 + v * t * math.cos(yaw0)
            y = y0 + v * t * math.sin(yaw0)
        hits = costmap.in_collision(np.stack([x, y, yaw], 1))
        if hits.any():
            k = int(np.argmax(hits))
            raise CollisionImminent(
                f"footprint meets an obstacle {t[k]:.2f} s ahead on the arc v={v:.2f} w={w:.2f}"
            )
