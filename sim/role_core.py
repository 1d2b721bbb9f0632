"""The runtime-free core of the ``sim`` role: one frame per control step, both clocks.

The runtime's role adapter (written once avsn.runtime lands) only has to: call
:meth:`SimRoleCore.start` in setup; each loop turn read ``r1_action`` (fresh or
None), ask :meth:`ready`, call :meth:`advance`, and write the returned blocks
with the frame's ``frame_id`` and ``capture_ns``.

Clocks (docs/runtime.md, "Clocks"):
- ``realtime``: the role runs at the control rate; each turn advances one step
  under the latest fresh action, or under zero velocity when it is stale.
- ``lockstep``: the simulator advances only when ``r1_action`` answers the
  latest frame (its ``answered_frame_id`` equals the frame just published), so
  a run is reproducible and as fast as the pipeline.

Training-mode truncation resets the world with the next episode seed, so the
role runs on without a supervisor's help.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Literal

from avsn.sim.config import SimConfig, WorldConfig
from avsn.sim.results import StepResult
from avsn.sim.role_io import (
    MotionCommand,
    camera_raw_fields,
    lidar_scan_fields,
    motion_from_action,
    robot_state_fields,
    world_truth_fields,
)
from avsn.sim.simulator import Simulator

Clock = Literal["realtime", "lockstep"]


class NotAnsweredError(RuntimeError):
    """lockstep: the action does not answer the latest frame, so the simulator may not advance."""


@dataclasses.dataclass
class RoleFrame:
    frame_id: int
    capture_ns: int  # CLOCK_MONOTONIC when the frame was rendered
    blocks: dict[str, dict]  # block name -> field dict, ready for Block.write
    command: MotionCommand | None  # the command that produced this frame (None for the first)
    result: StepResult


class SimRoleCore:
    def __init__(
        self,
        world: str | WorldConfig = "inspection",
        config: SimConfig | None = None,
        seed: int = 0,
        clock: Clock = "realtime",
        world_seed: int | None = None,
    ):
        if clock not in ("realtime", "lockstep"):
            raise ValueError(f"clock must be 'realtime' or 'lockstep', got {clock!r}")
        self.clock = clock
        self.seed = int(seed)
        self.sim = Simulator(world, config, world_seed=world_seed, windows=(), fisheye=True)
        self.frame_id = -1
        self.episode_seed = self.seed

    def close(self) -> None:
        self.sim.close()

    def start(self, first_frame_id: int = 0) -> RoleFrame:
        """Reset and make the first frame (``first_frame_id``: a restarted role continues its count)."""
        self.frame_id = first_frame_id - 1
        self.episode_seed = self.seed
        return self._frame(self.sim.reset(self.episode_seed), None)

    def ready(self, action: dict | None) -> bool:
        """Whether :meth:`advance` may run now with this action."""
        if self.clock == "realtime":
            return True
        return action is not None and int(action.get("answered_frame_id", -1)) == self.frame_id

    def advance(self, action: dict | None) -> RoleFrame:
        """One control step under ``action`` (the r1_action data, None when stale or missing)."""
        if self.frame_id < 0:
            raise RuntimeError("call start() before advance()")
        if self.clock == "lockstep" and not self.ready(action):
            got = None if action is None else action.get("answered_frame_id")
            raise NotAnsweredError(
                f"lockstep: r1_action answers frame {got}, the latest frame is {self.frame_id}"
            )
        expected = self.frame_id if self.clock == "lockstep" else None
        cmd = motion_from_action(action, expected_frame_id=expected)
        result = self.sim.step(cmd.linear_mps, cmd.angular_radps, panned=cmd.panned)
        if result.truncated:
            self.episode_seed += 1
            result = self.sim.reset(self.episode_seed)
        return self._frame(result, cmd)

    def _frame(self, result: StepResult, cmd: MotionCommand | None) -> RoleFrame:
        self.frame_id += 1
        blocks = {
            "camera_raw": camera_raw_fields(result),
            "robot_state": robot_state_fields(result),
            "lidar_scan": lidar_scan_fields(result),
            "world_truth": world_truth_fields(result),
        }
        return RoleFrame(self.frame_id, time.monotonic_ns(), blocks, cmd, result)
