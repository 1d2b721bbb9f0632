"""What a policy reads and what it asks for: the keys of its inputs and the :class:`Command`.

A contract of the bottom layer (docs/architecture.md, "Contracts"): the environments, the ``rl``
role, the evaluation and every policy build or read the same mapping and the same command, so it
lives below all of them.

What a policy may read (its ``inputs``) is one flat mapping, built the same way everywhere:

- the paper's observation keys (section 3.4, :data:`OBSERVATION_KEYS`): ``fused_image`` uint8
  [96,96,3], ``heat_vector`` float32 [192], ``vis_window`` int (0..4), ``imu`` float32 [3],
  ``target`` float32 [2], ``velocities`` float32 [2];
- the sensor keys of :data:`SENSOR_KEYS`: ``lidar_m`` float32 [306] (beam k at azimuth
  -pi + k 2pi/306 in the robot frame), ``pose`` float64 [6] (x_m, y_m, z_m, roll, pitch, yaw;
  localization is given, as Nav2 would have from AMCL), ``goal_xy`` float32 [2] (world frame),
  ``sim_time_s`` float.

In one process, :func:`policy_inputs` merges an environment's observation with its
``info["sensors"]``; the ``rl`` role fills the same keys from ``r1_observation``, ``lidar_scan``
and ``robot_state``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from avsn import action_codec as codec

OBSERVATION_KEYS = ("fused_image", "heat_vector", "vis_window", "imu", "target", "velocities")
SENSOR_KEYS = ("lidar_m", "pose", "goal_xy", "sim_time_s")


def policy_inputs(observation: Mapping[str, Any], info: Mapping[str, Any]) -> dict[str, Any]:
    """The mapping a policy's ``act`` reads, from an environment's observation and ``info``."""
    sensors = info.get("sensors", {})
    clash = set(observation) & set(sensors)
    if clash:
        raise KeyError(f"policy inputs: keys {sorted(clash)} are both in the observation and info['sensors']")
    return {**observation, **sensors}


@dataclass(frozen=True)
class Command:
    """What a policy asks of the rover for one control step (the content of ``r1_action``)."""

    action_index: int | None  # 0..179, or None for policies outside the discrete action space
    linear_mps: float
    angular_radps: float
    vis_window: int  # the window (0..4) for the next frame
    pan: int = 0  # the change applied to the window index this step: -1, 0 or +1

    @classmethod
    def from_action(cls, index: int, vis_window: int) -> Command:
        """Decode a 180-way action index (through :mod:`avsn.action_codec`) taken while at ``vis_window``."""
        act = codec.decode(index)
        nxt = codec.apply_pan(vis_window, act.pan_i)
        return cls(act.index, act.linear_mps, act.angular_radps, nxt, nxt - int(vis_window))
