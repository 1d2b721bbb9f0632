"""Nav2's progress checker and recovery behaviors (spin, wait, back up, clear costmaps).

:class:`ProgressChecker` is nav2_controller's SimpleProgressChecker: navigation has failed to make
progress when the robot has not left a circle of ``required_movement_radius_m`` within
``movement_time_allowance_s``. The behaviors are those of Nav2's behavior server, run by the
default navigate-to-pose tree in round-robin order (clear costmaps, spin, wait, back up); each is
a small state machine stepped at the control rate that returns (linear, angular) or None when done.
Spin and back up check their projected motion on the local costmap and stop early when it is not
free, as the behavior server does (simulate_ahead_time).
"""

from __future__ import annotations

import math

import numpy as np

from .controller import wrap
from .costmap import Costmap
from .params import RecoveryParams


class ProgressChecker:
    def __init__(self, params: RecoveryParams):
        self.p = params
        self.reset()

    def reset(self) -> None:
        self.anchor_xy: np.ndarray | None = None
        self.anchor_t = 0.0

    def check(self, xy: np.ndarray, t_s: float) -> bool:
        """True while progress is fine; False once the robot stalled for the allowance."""
        if self.anchor_xy is None or np.hypot(*(xy - self.anchor_xy)) > self.p.required_movement_radius_m:
            self.anchor_xy, self.anchor_t = np.array(xy, np.float64), t_s
            return True
        return t_s - self.anchor_t <= self.p.movement_time_allowance_s


class Behavior:
    name = "behavior"

    def __init__(self, params: RecoveryParams, control_hz: float):
        self.p = params
        self.dt = 1.0 / control_hz
        self.elapsed = 0.0

    def step(self, pose_xyyaw, costmap: Costmap | None) -> tuple[float, float] | None:
        self.elapsed += self.dt
        if self.elapsed > self.p.behavior_timeout_s:
            return None
        return self._step(pose_xyyaw, costmap)

    def _step(self, pose_xyyaw, costmap):
        raise NotImplementedError


class Wait(Behavior):
    name = "wait"

    def _step(self, pose_xyyaw, costmap):
        return None if self.elapsed > self.p.wait_s + 1e-9 else (0.0, 0.0)


class ClearCostmaps(Behavior):
    """Done at once: the policy clears its costmaps when it starts this behavior."""

    name = "clear"

    def _step(self, pose_xyyaw, costmap):
        return None


class Spin(Behavior):
    name = "spin"

    def __init__(self, params: RecoveryParams, control_hz: float):
        super().__init__(params, control_hz)
        self.turned = 0.0
        self.last_yaw: float | None = None
        self.w = 0.0

    def _step(self, pose_xyyaw, costmap):
        p = self.p
        yaw = pose_xyyaw[2]
        if self.last_yaw is not None:
            self.turned += abs(wrap(yaw - self.last_yaw))
        self.last_yaw = yaw
        left = p.spin_dist_rad - self.turned
        if left <= 0.01:
            return None
        # trapezoidal: accelerate, cruise, decelerate to stop at the target angle
        w = min(p.spin_max_rotational_vel, math.sqrt(2 * p.rotational_acc_lim * left))
        w = max(w, p.spin_min_rotational_vel)
        w = min(w, self.w + p.rotational_acc_lim * self.dt)
        if costmap is not None:
            horizon = min(p.simulate_ahead_time_s, left / max(w, 1e-3))
            yaws = yaw + np.linspace(self.dt, horizon, max(2, int(horizon / self.dt))) * w
            poses = np.stack([np.full_like(yaws, pose_xyyaw[0]), np.full_like(yaws, pose_xyyaw[1]), yaws], 1)
            if costmap.in_collision(poses).any():
                return None
        self.w = w
        return 0.0, w


class BackUp(Behavior):
    name = "backup"

    def __init__(self, params: RecoveryParams, control_hz: float):
        super().__init__(params, control_hz)
        self.start_xy: np.ndarray | None = None

    def _step(self, pose_xyyaw, costmap):
        p = self.p
        xy = np.asarray(pose_xyyaw[:2], np.float64)
        if self.start_xy is None:
            self.start_xy = xy
        if np.hypot(*(xy - self.start_xy)) >= p.backup_dist_m:
            return None
        if costmap is not None:
            yaw = pose_xyyaw[2]
            s = -np.linspace(self.dt, p.simulate_ahead_time_s, 20) * p.backup_speed_mps
            poses = np.stack([xy[0] + s * math.cos(yaw), xy[1] + s * math.sin(yaw), np.full_like(s, yaw)], 1)
            if costmap.in_collision(poses).any():
                return None
        return -p.backup_speed_mps, 0.0


ROUND_ROBIN = (ClearCostmaps, Spin, Wait, BackUp)  # Nav2's default recovery order
