"""``goal_seek_scan``: a scripted policy that drives to the goal and scans the windows on the way.

Not the AVSN agent and not a baseline of the paper: the documented stand-in that the default run
(``avsn-supervisor start``) drives with until the trained agent and the Nav2-like baseline land,
and a sanity check of the whole pipeline. It acts inside the paper's Discrete(180) space, through
:mod:`avsn.action_codec` like any agent would.

Movement, each step (steering on the 306-beam LiDAR, robot frame):
- for each of the codec's 12 heading offsets (-pi + k pi/6), the free distance along it: the
  nearest LiDAR return inside a corridor ``corridor_m`` wide around that direction (the rover is
  0.43 m wide); a heading is free when that distance is at least ``clear_m`` (or beyond the goal,
  when the goal is nearer);
- heading: the free offset closest to the goal's relative azimuth (none free: the most open one);
- speed: 0 (turn in place) when that heading is more than ``turn_in_place_deg`` off the nose or
  the corridor straight ahead is blocked within ``stop_range_m``; 0.2 m/s beyond
  ``slow_turn_deg``; else 0.7 m/s, or 0.35 m/s within ``slow_radius_m`` of the goal or of the
  nearest return straight ahead;
- stuck: after ``stuck_steps`` steps commanded forward while the wheel odometry reads under
  0.05 m/s (an obstacle below or above the LiDAR plane), it backs straight up at -0.5 m/s for
  ``stuck_steps`` steps, then aims 90 deg beside the goal on the freer side for twice as long, to
  get around what stopped it.

Gaze: the window sweeps center -> left -> far left -> left -> center -> right -> far right ->
right -> ..., one window every ``dwell_steps`` control steps (5 = 0.5 s at 10 Hz), so every
direction is looked at within 4 s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from avsn import action_codec as codec
from avsn.command import Command

from .policy import Policy

SCAN_WINDOWS = (2, 3, 4, 3, 2, 1, 0, 1)  # window indices (0 far right ... 4 far left)
SPEED_REVERSE, SPEED_STOP, SPEED_SLOW, SPEED_MEDIUM, SPEED_FAST = 0, 1, 2, 3, 4  # codec.SPEEDS_MPS
STRAIGHT = codec.NUM_HEADINGS // 2  # heading index of offset 0


class GoalSeekScanPolicy(Policy):
    name = "goal_seek_scan"
    inputs = ("target", "velocities", "lidar_m")

    def __init__(
        self,
        dwell_steps: int = 5,
        turn_in_place_deg: float = 60.0,
        slow_turn_deg: float = 30.0,
        slow_radius_m: float = 1.5,
        stop_range_m: float = 0.6,
        clear_m: float = 1.0,
        corridor_m: float = 0.6,
        stuck_steps: int = 10,
    ):
        super().__init__()
        if dwell_steps < 1:
            raise ValueError(f"goal_seek_scan: dwell_steps must be >= 1, got {dwell_steps}")
        self.dwell_steps = int(dwell_steps)
        self.turn_in_place_rad = math.radians(turn_in_place_deg)
        self.slow_turn_rad = math.radians(slow_turn_deg)
        self.slow_radius_m = float(slow_radius_m)
        self.stop_range_m = float(stop_range_m)
        self.clear_m = float(clear_m)
        self.corridor_m = float(corridor_m)
        self.stuck_steps = int(stuck_steps)
        self.reset()

    def reset(self) -> None:
        super().reset()
        self.steps = 0
        self.scan_i = 0
        self.stalled = 0  # consecutive steps commanded forward without moving
        self.backing = 0  # steps of reversing left
        self.detour = 0  # steps of aiming beside the goal left
        self.side = 1  # +1 left, -1 right: the side of the detour

    def _pan(self) -> int:
        """Pan choice toward the next window of the sweep, once per dwell period."""
        self.steps += 1
        if self.steps % self.dwell_steps:
            return codec.PAN_HOLD
        self.scan_i = (self.scan_i + 1) % len(SCAN_WINDOWS)
        delta = SCAN_WINDOWS[self.scan_i] - self.vis_window
        return codec.PAN_LEFT if delta > 0 else codec.PAN_RIGHT if delta < 0 else codec.PAN_HOLD

    def _free_distances(self, lidar_m: np.ndarray) -> np.ndarray:
        """[12] distance along each heading offset to the first return inside its corridor."""
        n = len(lidar_m)
        beams = -math.pi + np.arange(n) * (2 * math.pi / n)
        rel = beams[None, :] - np.asarray(codec.HEADING_OFFSETS_RAD)[:, None]  # [12, n]
        along, across = lidar_m[None, :] * np.cos(rel), np.abs(lidar_m[None, :] * np.sin(rel))
        inside = (along > 0) & (across < self.corridor_m / 2)
        return np.where(inside, along, np.inf).min(axis=1)

    def _heading(self, free_m: np.ndarray, dist_m: float, azimuth: float) -> int:
        """The free heading index closest to the goal azimuth (the most open one if none is free)."""
        free = free_m >= min(self.clear_m, dist_m)
        if not free.any():
            return int(np.argmax(free_m))
        offsets = np.asarray(codec.HEADING_OFFSETS_RAD)
        to_goal = np.abs(np.angle(np.exp(1j * (offsets - azimuth))))
        return int(np.argmin(np.where(free, to_goal, np.inf)))

    def act(self, inputs: Mapping[str, Any]) -> Command:
        dist_m, azimuth = (float(v) for v in np.asarray(inputs["target"]).reshape(2))
        free_m = self._free_distances(np.asarray(inputs["lidar_m"], np.float32))
        pan = self._pan()
        if self.backing:  # stuck recovery: straight back (turning could sweep a corner into it)
            self.backing -= 1
            self.side = 1 if free_m[STRAIGHT + 3] >= free_m[STRAIGHT - 3] else -1
            if not self.backing:
                self.detour = 2 * self.stuck_steps
            return self._command(codec.encode(SPEED_REVERSE, STRAIGHT, pan))
        if self.detour:  # then aim 90 deg beside the goal, on that side, to get around the obstacle
            self.detour -= 1
            azimuth += self.side * math.pi / 2
        heading_i = self._heading(free_m, dist_m, azimuth)
        turn = abs(codec.HEADING_OFFSETS_RAD[heading_i])
        ahead_m = float(free_m[STRAIGHT])
        if ahead_m < self.stop_range_m or turn > self.turn_in_place_rad:
            speed_i = SPEED_STOP
        elif turn > self.slow_turn_rad:
            speed_i = SPEED_SLOW
        elif min(dist_m, ahead_m) < self.slow_radius_m:
            speed_i = SPEED_MEDIUM
        else:
            speed_i = SPEED_FAST
        moving = abs(float(np.asarray(inputs["velocities"]).reshape(2)[0])) >= 0.05
        self.stalled = self.stalled + 1 if codec.SPEEDS_MPS[speed_i] > 0 and not moving else 0
        if self.stalled >= self.stuck_steps:
            self.stalled, self.backing = 0, self.stuck_steps
        return self._command(codec.encode(speed_i, heading_i, pan))
