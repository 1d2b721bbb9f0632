"""``goal_seek_scan``: a scripted policy that drives to the goal and scans the windows on the way.

Not the AVSN agent and not a baseline of the paper: the documented stand-in that the default run
(``avsn-supervisor start``) drives with until the trained agent and the Nav2-like baseline land,
and a sanity check of the whole pipeline. It acts inside the paper's Discrete(180) space, through
:mod:`avsn.agent.action_codec` like any agent would.

Movement, each step:
- heading: the codec's heading offset (-pi + k pi/6) nearest to the goal's relative azimuth;
- speed: 0 (turn in place) when the goal is more than ``turn_in_place_deg`` off the nose, 0.2 m/s
  beyond ``slow_turn_deg``, else 0.7 m/s, or 0.35 m/s within ``slow_radius_m`` of the goal;
- safety: when the LiDAR sees something closer than ``stop_range_m`` within +-30 deg of the nose,
  the speed is 0 and the heading turns +-90 deg toward the side with more room.

Gaze: the window sweeps center -> left -> far left -> left -> center -> right -> far right ->
right -> ..., one window every ``dwell_steps`` control steps (5 = 0.5 s at 10 Hz), so every
direction is looked at within 4 s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from . import action_codec as codec
from .policy import Command, Policy

SCAN_WINDOWS = (2, 3, 4, 3, 2, 1, 0, 1)  # window indices (0 far right ... 4 far left)
SPEED_STOP, SPEED_SLOW, SPEED_MEDIUM, SPEED_FAST = 1, 2, 3, 4  # indices into codec.SPEEDS_MPS


def nearest_heading_index(azimuth_rad: float) -> int:
    """The codec heading index whose offset is closest to ``azimuth_rad`` (wrapping at +-pi)."""
    step = 2 * math.pi / codec.NUM_HEADINGS
    return round((azimuth_rad + math.pi) / step) % codec.NUM_HEADINGS


class GoalSeekScanPolicy(Policy):
    name = "goal_seek_scan"
    inputs = ("target", "lidar_m")

    def __init__(
        self,
        dwell_steps: int = 5,
        turn_in_place_deg: float = 60.0,
        slow_turn_deg: float = 30.0,
        slow_radius_m: float = 1.5,
        stop_range_m: float = 0.6,
    ):
        super().__init__()
        if dwell_steps < 1:
            raise ValueError(f"goal_seek_scan: dwell_steps must be >= 1, got {dwell_steps}")
        self.dwell_steps = int(dwell_steps)
        self.turn_in_place_rad = math.radians(turn_in_place_deg)
        self.slow_turn_rad = math.radians(slow_turn_deg)
        self.slow_radius_m = float(slow_radius_m)
        self.stop_range_m = float(stop_range_m)
        self.reset()

    def reset(self) -> None:
        super().reset()
        self.steps = 0
        self.scan_i = 0

    def _pan(self) -> int:
        """Pan choice toward the next window of the sweep, once per dwell period."""
        self.steps += 1
        if self.steps % self.dwell_steps:
            return codec.PAN_HOLD
        self.scan_i = (self.scan_i + 1) % len(SCAN_WINDOWS)
        delta = SCAN_WINDOWS[self.scan_i] - self.vis_window
        return codec.PAN_LEFT if delta > 0 else codec.PAN_RIGHT if delta < 0 else codec.PAN_HOLD

    def _blocked_turn(self, lidar_m: np.ndarray) -> float | None:
        """None when the way ahead is clear, else the heading (+-pi/2) toward the roomier side."""
        n = len(lidar_m)
        az = -math.pi + np.arange(n) * (2 * math.pi / n)
        ahead = np.abs(az) < math.radians(30)
        if float(np.min(lidar_m[ahead])) >= self.stop_range_m:
            return None
        left = float(np.mean(lidar_m[(az > math.radians(30)) & (az < math.radians(120))]))
        right = float(np.mean(lidar_m[(az < -math.radians(30)) & (az > -math.radians(120))]))
        return math.pi / 2 if left >= right else -math.pi / 2

    def act(self, inputs: Mapping[str, Any]) -> Command:
        dist_m, azimuth = (float(v) for v in np.asarray(inputs["target"]).reshape(2))
        turn = self._blocked_turn(np.asarray(inputs["lidar_m"], np.float32))
        if turn is not None:
            speed_i, azimuth = SPEED_STOP, turn
        elif abs(azimuth) > self.turn_in_place_rad:
            speed_i = SPEED_STOP
        elif abs(azimuth) > self.slow_turn_rad:
            speed_i = SPEED_SLOW
        else:
            speed_i = SPEED_MEDIUM if dist_m < self.slow_radius_m else SPEED_FAST
        index = codec.encode(speed_i, nearest_heading_index(azimuth), self._pan())
        return self._command(index)
