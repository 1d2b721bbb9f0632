"""What one simulator step returns (:class:`StepResult`) and its plain-data form (:func:`step_info`).

The result types are the simulator's output contract: the ``sim`` role publishes them to the
runtime's blocks (:mod:`avsn.sim.role_io`), the environments turn them into observations and
``info`` (:mod:`avsn.envs.env`, :mod:`avsn.envs.sources`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from avsn.sim.reward import RewardTerms
from avsn.sim.sensors import Image


@dataclasses.dataclass
class SensorFrame:
    windows: dict[int, Image]  # fast-path pinhole windows that were asked for (index -> image)
    fisheye: Image | None  # the full 640 x 640 fisheye when asked for
    lidar_m: np.ndarray  # float32 [306]


@dataclasses.dataclass
class Proprio:
    imu: np.ndarray  # float32 [3]: roll, pitch, yaw (rad)
    velocities: np.ndarray  # float32 [2]: wheel odometry linear m/s, angular rad/s
    target: np.ndarray  # float32 [2]: goal distance m, relative azimuth rad (left positive)


@dataclasses.dataclass
class GroundTruth:
    """For evaluation and logging only; no policy reads it."""

    time_s: float
    step: int  # within the episode
    episode: int
    goals_reached: int
    robot_pose: np.ndarray  # float64 [6]: x, y, z, roll, pitch, yaw
    goal_xy: np.ndarray  # float64 [2]
    ped_xy: np.ndarray  # float64 [N,2]
    ped_vel: np.ndarray  # float64 [N,2]
    ped_dist_m: np.ndarray  # float64 [N]: rover footprint to pedestrian body, surface to surface
    ped_contact: np.ndarray  # bool [N]: touching the rover
    blocked: bool  # the rover pushed against an obstacle this step

    @property
    def contact_count(self) -> int:
        return int(self.ped_contact.sum()) + int(self.blocked)


@dataclasses.dataclass
class StepResult:
    frame: SensorFrame
    proprio: Proprio
    reward: RewardTerms
    truth: GroundTruth
    goal_reached: bool = False
    timed_out: bool = False  # goal timeout: robot and pedestrians were respawned
    truncated: bool = False  # training episode length reached


def step_info(result: StepResult, command: dict, episode_base: int = 0) -> dict:
    """A step as the environments' ``info`` (sensors, reward_terms, truth, events, command):
    plain numpy values and private copies, so vector environments can pickle it. The gymnasium
    environment and the evaluation's simulator-only source both use it, so their records agree."""
    t = result.truth
    return {
        "sensors": {
            "lidar_m": np.array(result.frame.lidar_m, np.float32),
            "pose": np.array(t.robot_pose, np.float64),
            "goal_xy": np.array(t.goal_xy, np.float32),
            "sim_time_s": float(t.time_s),
        },
        "reward_terms": {k: float(v) for k, v in result.reward.as_dict().items()},
        "truth": {
            "time_s": float(t.time_s),
            "step": int(t.step),
            "episode": int(t.episode) - episode_base,
            "goals_reached": int(t.goals_reached),
            "robot_pose": np.array(t.robot_pose, np.float64),
            "goal_xy": np.array(t.goal_xy, np.float64),
            "ped_xy": np.array(t.ped_xy, np.float64),
            "ped_vel": np.array(t.ped_vel, np.float64),
            "ped_dist_m": np.array(t.ped_dist_m, np.float64),
            "ped_contact": np.array(t.ped_contact, bool),
            "blocked": bool(t.blocked),
        },
        "events": {"goal_reached": bool(result.goal_reached), "timed_out": bool(result.timed_out)},
        "command": command,
    }
