"""The pure data layer of the ``sim`` runtime role (docs/architecture.md, "Contracts").

Turns one simulator step into the exact field dicts of the blocks the sim role
writes (``camera_raw``, ``robot_state``, ``lidar_scan``, ``world_truth``), with
the dtypes and shapes of shm_layout.yaml, and turns the ``r1_action`` block it
reads back into a motion command, with zero velocity whenever the action is
missing, stale, not ok, or answers another frame. The runtime adapter (the
role class with setup / step / teardown) only moves these dicts in and out of
blocks.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from avsn import camera_model as cm
from avsn.action_codec import pan_chosen
from avsn.limits import LIDAR_BEAMS, MAX_PEDESTRIANS
from avsn.sim.results import StepResult


class BlockShapeError(ValueError):
    """A value does not fit the field of the block it is meant for."""


def camera_raw_fields(result: StepResult) -> dict[str, np.ndarray]:
    """camera_raw: rgb uint8 [640,640,3], depth_m float32 [640,640] (range), person_id uint8 [640,640]."""
    fe = result.frame.fisheye
    if fe is None:
        raise BlockShapeError("camera_raw needs the fisheye frame: step the simulator with fisheye=True")
    n = cm.FISHEYE_SIZE_PX
    out = {
        "rgb": np.ascontiguousarray(fe.rgb, dtype=np.uint8),
        "depth_m": np.ascontiguousarray(fe.depth_m, dtype=np.float32),
        "person_id": np.ascontiguousarray(fe.person_id, dtype=np.uint8),
    }
    for name, shape in (("rgb", (n, n, 3)), ("depth_m", (n, n)), ("person_id", (n, n))):
        if out[name].shape != shape:
            raise BlockShapeError(f"camera_raw.{name}: expected shape {shape}, got {out[name].shape}")
    return out


def robot_state_fields(result: StepResult) -> dict[str, np.ndarray]:
    t = result.truth
    return {
        "pose": np.asarray(t.robot_pose, dtype=np.float64).reshape(6),
        "imu": np.asarray(result.proprio.imu, dtype=np.float32).reshape(3),
        "velocities": np.asarray(result.proprio.velocities, dtype=np.float32).reshape(2),
        "goal_xy": np.asarray(t.goal_xy, dtype=np.float32).reshape(2),
        "target": np.asarray(result.proprio.target, dtype=np.float32).reshape(2),
        "sim_time_s": np.float64(t.time_s),
    }


def lidar_scan_fields(result: StepResult) -> dict[str, np.ndarray]:
    ranges = np.asarray(result.frame.lidar_m, dtype=np.float32)
    if ranges.shape != (LIDAR_BEAMS,):
        raise BlockShapeError(f"lidar_scan.ranges_m: expected shape ({LIDAR_BEAMS},), got {ranges.shape}")
    return {"ranges_m": ranges}


def _padded(values: np.ndarray, shape: tuple[int, ...], dtype) -> np.ndarray:
    out = np.zeros(shape, dtype=dtype)
    values = np.asarray(values)
    if len(values) > shape[0]:
        raise BlockShapeError(f"world_truth holds at most {shape[0]} pedestrians, got {len(values)}")
    out[: len(values)] = values
    return out


def world_truth_fields(result: StepResult) -> dict[str, np.ndarray]:
    """world_truth: pedestrians padded to 3 (with count), closest distances, contacts, goal, counters."""
    t = result.truth
    n = len(t.ped_xy)
    dist = np.full(MAX_PEDESTRIANS, np.inf, dtype=np.float32)  # padding: nobody there
    dist[:n] = t.ped_dist_m
    return {
        "ped_xy": _padded(t.ped_xy, (MAX_PEDESTRIANS, 2), np.float32),
        "ped_vel": _padded(t.ped_vel, (MAX_PEDESTRIANS, 2), np.float32),
        "ped_count": np.int32(n),
        "closest_dist_m": dist,
        "contact_count": np.int32(t.contact_count),
        "goal_xy": np.asarray(t.goal_xy, dtype=np.float32).reshape(2),
        "episode": np.int64(t.episode),
        "goals_reached": np.int64(t.goals_reached),
        "step": np.int64(t.step),
    }


@dataclasses.dataclass(frozen=True)
class MotionCommand:
    linear_mps: float
    angular_radps: float
    panned: bool  # a non-zero pan was chosen (reward's pan penalty)
    vis_window: int
    stale: bool  # True when the command was replaced by a stop


STOP = MotionCommand(0.0, 0.0, False, cm.CENTER_WINDOW, True)


def motion_from_action(action: dict | None, expected_frame_id: int | None = None) -> MotionCommand:
    """Motion command from an ``r1_action`` snapshot's data (None = missing or stale).

    Zero velocity when there is no fresh action, when its ``stop_reason`` is not
    0 (ok), or, in lockstep (``expected_frame_id`` given), when it answers a
    different frame. The window of a stale action is kept (gaze is harmless).
    """
    if action is None:
        return STOP
    window = int(action.get("vis_window", cm.CENTER_WINDOW))
    window = min(max(window, 0), len(cm.WINDOW_YAWS_DEG) - 1)
    stopped = dataclasses.replace(STOP, vis_window=window)
    if int(action.get("stop_reason", 0)) != 0:
        return stopped
    if expected_frame_id is not None and int(action.get("answered_frame_id", -1)) != expected_frame_id:
        return stopped
    linear, angular = float(action["linear_mps"]), float(action["angular_radps"])
    if not (np.isfinite(linear) and np.isfinite(angular)):
        return stopped
    panned = pan_chosen(int(action.get("action_index", -1)), int(action.get("pan", 0)))
    return MotionCommand(linear, angular, panned, window, False)
