"""The one encoder/decoder of AVSN's Discrete(180) action (paper 3.4; docs/architecture.md).

    Discrete(180) = (5 speeds x 12 heading offsets) x 3 pans
    index = (speed_i * 12 + heading_i) * 3 + pan_i

- speeds (m/s): ``SPEEDS_MPS = (-0.5, 0.0, 0.2, 0.35, 0.7)`` (paper);
- heading offsets (rad, relative to the current yaw): ``-pi + k * pi / 6``, k = 0..11, i.e. twelve
  targets uniformly spaced in [-pi, pi) (paper); k = 6 is straight ahead;
- pans: 0 = left (window index + 1, +30 deg yaw, counter-clockwise seen from above), 1 = hold,
  2 = right (index - 1); the window index is clipped to 0..4 (five windows, 2 = center).

The sim is commanded by (linear m/s, angular rad/s) only. The paper does not say how a heading target
becomes an angular rate; this module fixes it as a proportional heading controller,
``angular = clip(HEADING_GAIN_PER_S * heading_offset, -MAX_ANGULAR_RADPS, MAX_ANGULAR_RADPS)``, with
the linear velocity the chosen speed. Nothing else in the project decodes actions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from avsn.camera_model import CENTER_WINDOW as CENTER_WINDOW  # re-exported: the codec's users need it
from avsn.camera_model import WINDOW_YAWS_DEG

SPEEDS_MPS: tuple[float, ...] = (-0.5, 0.0, 0.2, 0.35, 0.7)
NUM_HEADINGS = 12
HEADING_OFFSETS_RAD: tuple[float, ...] = tuple(-math.pi + k * math.pi / 6 for k in range(NUM_HEADINGS))
PAN_LEFT, PAN_HOLD, PAN_RIGHT = 0, 1, 2
PAN_DELTAS: tuple[int, ...] = (+1, 0, -1)  # window-index change per pan choice
NUM_PANS = 3
NUM_WINDOWS = len(WINDOW_YAWS_DEG)  # the windows and their yaws are the camera model's
NUM_ACTIONS = len(SPEEDS_MPS) * NUM_HEADINGS * NUM_PANS  # 180

# Heading controller (our choice; the paper is silent): reach a heading offset in about 1 s.
HEADING_GAIN_PER_S = 1.0
MAX_ANGULAR_RADPS = 1.0


class ActionError(ValueError):
    """An action index or component outside its range (the message names it and the range)."""


@dataclass(frozen=True)
class RoverAction:
    index: int
    speed_i: int
    heading_i: int
    pan_i: int

    @property
    def speed_mps(self) -> float:
        return SPEEDS_MPS[self.speed_i]

    @property
    def heading_offset_rad(self) -> float:
        return HEADING_OFFSETS_RAD[self.heading_i]

    @property
    def pan_delta(self) -> int:
        """-1, 0 or +1: the change this action asks of the window index (before clipping)."""
        return PAN_DELTAS[self.pan_i]

    @property
    def linear_mps(self) -> float:
        return self.speed_mps

    @property
    def angular_radps(self) -> float:
        w = HEADING_GAIN_PER_S * self.heading_offset_rad
        return max(-MAX_ANGULAR_RADPS, min(MAX_ANGULAR_RADPS, w))


def encode(speed_i: int, heading_i: int, pan_i: int) -> int:
    """(speed, heading, pan) component indices -> flat action index in 0..179."""
    for name, value, n in (("speed_i", speed_i, len(SPEEDS_MPS)), ("heading_i", heading_i, NUM_HEADINGS)):
        if not 0 <= int(value) < n:
            raise ActionError(f"{name}={value} outside 0..{n - 1}")
    if not 0 <= int(pan_i) < NUM_PANS:
        raise ActionError(f"pan_i={pan_i} outside 0..{NUM_PANS - 1}")
    return (int(speed_i) * NUM_HEADINGS + int(heading_i)) * NUM_PANS + int(pan_i)


def decode(index: int) -> RoverAction:
    """Flat action index in 0..179 -> :class:`RoverAction`."""
    i = int(index)
    if not 0 <= i < NUM_ACTIONS:
        raise ActionError(f"action index {index} outside 0..{NUM_ACTIONS - 1}")
    move, pan_i = divmod(i, NUM_PANS)
    speed_i, heading_i = divmod(move, NUM_HEADINGS)
    return RoverAction(i, speed_i, heading_i, pan_i)


def apply_pan(vis_window: int, pan_i: int) -> int:
    """The window index after pan choice ``pan_i`` from ``vis_window``, clipped to 0..4."""
    if not 0 <= int(vis_window) < NUM_WINDOWS:
        raise ActionError(f"vis_window={vis_window} outside 0..{NUM_WINDOWS - 1}")
    if not 0 <= int(pan_i) < NUM_PANS:
        raise ActionError(f"pan_i={pan_i} outside 0..{NUM_PANS - 1}")
    return max(0, min(NUM_WINDOWS - 1, int(vis_window) + PAN_DELTAS[int(pan_i)]))


def hold_pan(index: int) -> int:
    """The action with the same speed and heading and the pan branch at hold: how the Attention
    ablation's fixed gaze reads every action (pans do nothing and cost nothing)."""
    a = decode(index)
    return encode(a.speed_i, a.heading_i, PAN_HOLD)


def pan_chosen(action_index: int | None, applied_pan: int) -> bool:
    """Whether a non-zero pan was *chosen* (paper 3.4: the -0.02 pan penalty).

    For an index of the 180-way space it is the pan branch, so that "left" at the leftmost window
    still costs the penalty although the clamp leaves the window where it was; for a policy
    outside that space (``action_index`` None or -1) it is the pan that was applied.
    """
    if action_index is None or int(action_index) < 0:
        return int(applied_pan) != 0
    return decode(action_index).pan_i != PAN_HOLD
