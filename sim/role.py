"""The ``sim`` runtime role: the pybullet world as the pipeline's camera, robot and ground truth.

A thin adapter (docs/runtime.md "Roles"): :class:`~avsn.sim.role_core.SimRoleCore` does the
work and returns the field dicts; this class moves them in and out of blocks. It writes
``camera_raw``, ``robot_state``, ``lidar_scan`` and ``world_truth`` once per control step, all with
the same ``frame_id`` and ``capture_ns`` (the render time), and drives the rover with the command in
``r1_action``: zero velocity whenever that is stale, invalid or says stop.

Clocks: in ``realtime`` the role runs at its ``rate_hz`` (10 Hz, the paper's control rate). In
``lockstep`` it is the clock owner: the runtime loop publishes frame k, waits until ``r1_action``
answers k, and only then lets the simulator advance, so a run is reproducible.

A run without an ``rl`` role (no ``r1_action`` block) drives nothing: the rover stands and the
pedestrians walk, which is what a camera/perception debug run wants. Lockstep needs the answer
and refuses such a run.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from avsn.config import load_yaml
from avsn.runtime.params_check import RoleParamsError, check_file
from avsn.runtime.role import Role
from avsn.runtime.wiring import Wiring
from avsn.sim.config import SimConfig
from avsn.sim.layout import WORLD_NAMES
from avsn.sim.role_core import SimRoleCore

ACTION_BLOCK = "r1_action"
OUTPUT_BLOCKS = ("camera_raw", "robot_state", "lidar_scan", "world_truth")


class SimRoleError(ValueError):
    """The sim role's parameters do not fit the run."""


def action_of(snap) -> dict | None:
    """The r1_action data the core drives by; None when missing or stale (realtime: the loop hands
    us None once r1_action is older than its max_age_ms). ``valid = 0`` is rl saying "no meaningful
    command": it still answers its frame (lockstep must advance) but with a stop."""
    if not snap:  # Empty / Stale / Torn, or no r1_action wired
        return None
    if snap.valid:
        return snap.data
    return {"answered_frame_id": snap.frame_id, "stop_reason": 2, "linear_mps": 0.0, "angular_radps": 0.0}


class SimRole(Role):
    @dataclasses.dataclass(frozen=True)
    class Params:
        world: str = "inspection"  # a packaged world name or a world YAML path
        seed: int = 0  # episode seed; episode i after truncation uses seed + i
        # the layout seed, fixed for the whole run; None: a new layout every episode (from its seed).
        # Each rebuild leaks ~0.9 MB inside pybullet (docs/benchmarks.md "Memory over time")
        world_seed: int | None = None
        config: str | None = None  # SimConfig YAML (None: the paper's defaults)

    @classmethod
    def validate_params(cls, params: Params) -> None:
        if params.world not in WORLD_NAMES and not Path(params.world).is_file():
            raise RoleParamsError(
                "world",
                f"unknown world {params.world!r} (known: {', '.join(WORLD_NAMES)}, or a world YAML path)",
            )
        check_file("config", params.config, "sim config")

    def __init__(self, ctx, params: Params):
        super().__init__(ctx, params)
        self.driven = ACTION_BLOCK in ctx.layout.blocks
        if self.driven:
            self.wiring = Wiring(inputs=[ACTION_BLOCK], outputs=OUTPUT_BLOCKS, answer=ACTION_BLOCK)
        else:
            self.wiring = Wiring(outputs=OUTPUT_BLOCKS)
        if not self.driven and ctx.clock == "lockstep":
            raise SimRoleError(
                "sim: the lockstep clock needs an r1_action writer (an rl role, or --except rl "
                "with a driver attached); this run has none"
            )
        self.core: SimRoleCore | None = None

    def setup(self) -> None:
        p = self.params
        config = load_yaml(SimConfig, p.config) if p.config else None
        self.core = SimRoleCore(p.world, config, seed=p.seed, clock=self.ctx.clock, world_seed=p.world_seed)
        self.log.info("world %s ready (seed %d, clock %s)", p.world, p.seed, self.ctx.clock)

    def step(self, inputs) -> None:
        if self.core.frame_id < 0:
            frame = self.core.start(first_frame_id=self.frame_id)
        else:
            frame = self.core.advance(action_of(inputs.get(ACTION_BLOCK)))
        for name in OUTPUT_BLOCKS:
            self.write(name, frame.blocks[name], capture_ns=frame.capture_ns, frame_id=frame.frame_id)

    def teardown(self) -> None:
        if self.core is not None:
            self.core.close()
