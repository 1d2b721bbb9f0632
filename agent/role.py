"""The ``rl`` runtime role: a policy (loaded by name) drives the rover from ``r1_observation``.

docs/architecture.md "Policies" and "Contracts" (the policy inputs). Triggered by each
``r1_observation``; the policy's ``act`` reads one flat mapping built exactly as
:func:`avsn.command.policy_inputs` builds it in one process: the observation fields, plus
``lidar_m`` (``lidar_scan.ranges_m``), ``pose``, ``goal_xy`` and ``sim_time_s`` (``robot_state``)
when the policy's ``inputs`` name them (only those blocks are attached). The command goes to
``r1_action`` answering the observation's frame (lockstep advances on it).

Episodes: in sim runs the role also reads ``world_truth`` (never required, never handed to the
policy) and resets the policy when its ``episode`` counter changes: a new training episode or a
goal-timeout respawn, where the robot was moved and a recurrent or mapping policy must forget.

Safety: when ``r1_observation`` is stale (realtime: nothing newer within its max_age_ms) or
invalid, rl commands zero velocity and says why (``stop_reason`` 1 stale, 2 invalid); at
shutdown it writes a last stop (3). ``record: PATH`` appends every step (frame id, the observation
and the command) to a msgpack stream, readable with :func:`read_recording`.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Any

import msgpack
import numpy as np

from avsn.command import OBSERVATION_KEYS, Command
from avsn.errors import Unavailable
from avsn.registry import POLICIES
from avsn.runtime.params_check import RoleParamsError, check_file, check_name
from avsn.runtime.role import Role
from avsn.runtime.wiring import Wiring

from .policy import load_policy
from .shipped import shipped_policy

OBSERVATION_BLOCK = "r1_observation"
ACTION_BLOCK = "r1_action"
EPISODE_BLOCK = "world_truth"  # sim runs only: its episode counter tells rl when to reset the policy
# sensor key -> (block, field)
SENSOR_FIELDS = {
    "lidar_m": ("lidar_scan", "ranges_m"),
    "pose": ("robot_state", "pose"),
    "goal_xy": ("robot_state", "goal_xy"),
    "sim_time_s": ("robot_state", "sim_time_s"),
}
STOP_OK, STOP_STALE, STOP_INVALID, STOP_SHUTDOWN = 0, 1, 2, 3


class RLRoleError(ValueError):
    """The rl role's policy needs an input that this run does not provide."""


def encode_array(a: np.ndarray) -> dict:
    a = np.array(a, order="C")  # (ascontiguousarray would turn a scalar into shape [1])
    return {"dtype": a.dtype.str, "shape": list(a.shape), "data": a.tobytes()}


def decode_array(d: dict) -> np.ndarray:
    return np.frombuffer(d["data"], dtype=np.dtype(d["dtype"])).reshape(d["shape"]).copy()


def read_recording(path: str | Path) -> list[dict]:
    """The records of an rl ``record`` file: frame_id, capture_ns, observation (arrays), command."""
    out = []
    with open(path, "rb") as f:
        for rec in msgpack.Unpacker(f, raw=False):
            rec["observation"] = {k: decode_array(v) for k, v in rec["observation"].items()}
            out.append(rec)
    return out


def observation_inputs(snap_data: dict) -> dict[str, Any]:
    """r1_observation fields -> the observation keys (vis_window a Python int)."""
    obs = {k: snap_data[k] for k in OBSERVATION_KEYS}
    obs["vis_window"] = int(obs["vis_window"])
    return obs


class RLRole(Role):
    @dataclasses.dataclass(frozen=True)
    class Params:
        policy: str = "goal_seek_scan"
        policy_params: dict[str, Any] = dataclasses.field(default_factory=dict)
        record: str | None = None  # msgpack file of every step (observation + command)
        # torch intra-op threads of this role's process: a policy network at batch 1 gains nothing
        # from a second thread and stalls when another role holds the other core
        threads: int = 1

    @classmethod
    def validate_params(cls, params: Params) -> None:
        if ":" not in params.policy:  # a "module:Class" of the user's own is checked when it loads
            check_name("policy", params.policy, POLICIES.names(), "policy")
        if params.policy == "dreamer" and "checkpoint" not in params.policy_params:
            try:  # without a checkpoint the dreamer policy is the shipped one: is there one?
                shipped_policy()
            except Unavailable as e:
                raise RoleParamsError("policy_params.checkpoint", str(e)) from None
        for key in ("checkpoint", "weights"):
            check_file(f"policy_params.{key}", params.policy_params.get(key), f"policy {key}")
        if not (isinstance(params.threads, int) and params.threads >= 1):
            raise RoleParamsError(
                "threads", f"expected a positive torch thread count, got {params.threads!r}"
            )

    def __init__(self, ctx, params: Params):
        super().__init__(ctx, params)
        self.policy = load_policy(params.policy, **params.policy_params)
        blocks = ctx.layout.blocks
        inputs, latest = [OBSERVATION_BLOCK], []
        self.sensor_keys = [k for k in self.policy.inputs if k in SENSOR_FIELDS]
        for key in self.sensor_keys:
            block = SENSOR_FIELDS[key][0]
            if block not in blocks:
                raise RLRoleError(
                    f"rl: policy {params.policy!r} reads {key!r} from block {block!r}, which this run lacks"
                )
            if block not in inputs:
                inputs.append(block)
        unknown = [k for k in self.policy.inputs if k not in SENSOR_FIELDS and k not in OBSERVATION_KEYS]
        if unknown:
            raise RLRoleError(f"rl: policy {params.policy!r} reads unknown inputs {unknown}")
        if EPISODE_BLOCK in blocks:
            # optional (not required) and read as the latest value: a run without a sim (video,
            # camera) never writes it, and lockstep must not wait for it
            inputs.append(EPISODE_BLOCK)
            latest.append(EPISODE_BLOCK)
        self.wiring = Wiring(
            inputs=inputs,
            # the observation and every sensor block the policy reads (not world_truth)
            required=[b for b in inputs if b not in latest],
            trigger=OBSERVATION_BLOCK,
            latest=latest,
            outputs=[ACTION_BLOCK],
        )
        self._episode: int | None = None
        self._record = None

    def setup(self) -> None:
        if "torch" in sys.modules:  # a learned policy (the scripted ones never import torch)
            sys.modules["torch"].set_num_threads(self.params.threads)
        self.policy.reset()
        if self.params.record:
            Path(self.params.record).parent.mkdir(parents=True, exist_ok=True)
            self._record = open(self.params.record, "ab")  # noqa: SIM115 (closed in teardown)
        self.log.info("policy %s (inputs: %s)", self.params.policy, ", ".join(self.policy.inputs) or "none")

    def step(self, inputs) -> None:
        obs = inputs[OBSERVATION_BLOCK]
        truth = inputs.get(EPISODE_BLOCK)
        if truth and truth.valid:
            episode = int(truth.data["episode"])
            if self._episode is not None and episode != self._episode:
                self.policy.reset()
                self.log.info("episode %d: policy reset", episode)
            self._episode = episode
        mapping = observation_inputs(obs.data)
        for key in self.sensor_keys:
            block, field = SENSOR_FIELDS[key]
            value = inputs[block].data[field]
            mapping[key] = float(value) if key == "sim_time_s" else value
        cmd = self.policy.act(mapping)
        self._write(cmd, STOP_OK, obs.frame_id, obs.capture_ns)
        if self._record is not None:
            rec = {
                "frame_id": int(obs.frame_id),
                "capture_ns": int(obs.capture_ns),
                "observation": {k: encode_array(np.asarray(obs.data[k])) for k in obs.data},
                "command": dataclasses.asdict(cmd),
            }
            self._record.write(msgpack.packb(rec, use_bin_type=True))
            self._record.flush()

    def _write(self, cmd: Command | None, reason: int, frame_id: int, capture_ns: int | None = None) -> None:
        window = self.policy.vis_window if cmd is None else cmd.vis_window
        fields = {
            "action_index": np.int32(-1 if cmd is None or cmd.action_index is None else cmd.action_index),
            "linear_mps": np.float32(0.0 if cmd is None else cmd.linear_mps),
            "angular_radps": np.float32(0.0 if cmd is None else cmd.angular_radps),
            "vis_window": np.int32(window),
            "pan": np.int8(0 if cmd is None else cmd.pan),
            "stop_reason": np.int32(reason),
            "answered_frame_id": np.int64(frame_id),
        }
        kwargs = {} if capture_ns is None else {"capture_ns": capture_ns}
        self.write(ACTION_BLOCK, fields, frame_id=frame_id, **kwargs)

    def on_unusable_inputs(self, inputs, missing) -> None:
        obs = inputs.get(OBSERVATION_BLOCK)
        reason = STOP_STALE if any(not inputs[b].ok for b in missing) else STOP_INVALID
        frame_id = obs.frame_id if obs else self._last_answer()
        self._write(None, reason, frame_id)

    def _last_answer(self) -> int:
        out = self.writers[ACTION_BLOCK]
        return out.latest_meta().frame_id if out.publish_count else -1

    def teardown(self) -> None:
        try:
            if self.writers.get(ACTION_BLOCK) is not None:
                self._write(None, STOP_SHUTDOWN, self._last_answer())
        finally:
            if self._record is not None:
                self._record.close()
