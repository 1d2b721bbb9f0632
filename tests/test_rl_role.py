"""The rl role: answers each observation with the policy's command, stops the robot (and says why)
when the observation is stale or invalid, and refuses a policy whose inputs the run lacks. Also the
scripted goal_seek_scan policy it drives with by default."""

from __future__ import annotations

import logging
import math
import time

import numpy as np
import pytest
from runtime_helpers import Run, unique_run_id

from avsn import action_codec as codec
from avsn.agent.policy import available_policies, load_policy
from avsn.agent.role import STOP_INVALID, STOP_OK, STOP_STALE, RLRole, RLRoleError
from avsn.agent.scripted import SCAN_WINDOWS
from avsn.command import policy_inputs
from avsn.envs.env import AVSNEnv
from avsn.runtime.layout import load_layout
from avsn.runtime.role import RoleContext
from avsn.runtime.run_config import RoleConfig

MOVING = np.array([0.5, 0.0], np.float32)  # wheel odometry of a rover that is moving
CONFIG = """
clock: realtime
roles:
  - {name: fusion, kind: fusion}
  - {name: rl, kind: rl, params: {policy: random, policy_params: {seed: 0}}}
"""


def observation_data():
    return {
        "fused_image": np.zeros((96, 96, 3), np.uint8),
        "heat_vector": np.zeros(192, np.float32),
        "vis_window": np.int32(2),
        "imu": np.zeros(3, np.float32),
        "target": np.array([5.0, 0.0], np.float32),
        "velocities": np.zeros(2, np.float32),
        "inputs_fresh": np.uint8(1),
    }


def observation(frame_id, block, valid=True):
    block.write(observation_data() if valid else None, frame_id=frame_id, valid=valid)


def test_rl_answers_then_stops_on_stale_and_invalid_observations(tmp_path, monkeypatch):
    monkeypatch.setenv("AVSN_RUN_DIR", str(tmp_path / "runs"))
    config = tmp_path / "run_rl.yaml"
    config.write_text(CONFIG)
    run = Run(tmp_path, config, unique_run_id("rl"), "--except", "fusion", "--duration", "60")
    try:
        run.wait_manifest(timeout=30)
        obs, action = run.block("r1_observation"), run.block("r1_action")
        run.wait_for(lambda: run.block("status_rl").read().ok, what="rl running")
        for k in range(5):
            observation(k, obs)
            a = run.wait_for(
                lambda k=k: (s := action.read()) and s.data["answered_frame_id"] == k and s,
                what=f"answer to frame {k}",
            )
            assert int(a.data["stop_reason"]) == STOP_OK and 0 <= int(a.data["action_index"]) < 180
            time.sleep(0.05)
        # nothing new for longer than r1_observation's max_age_ms (200 ms): a stop, saying "stale"
        stale = run.wait_for(
            lambda: (s := action.read()) and int(s.data["stop_reason"]) == STOP_STALE and s,
            timeout=5,
            what="the stale stop",
        )
        assert float(stale.data["linear_mps"]) == 0.0 and float(stale.data["angular_radps"]) == 0.0
        observation(5, obs, valid=False)
        invalid = run.wait_for(
            lambda: (s := action.read()) and int(s.data["stop_reason"]) == STOP_INVALID and s,
            timeout=5,
            what="the invalid stop",
        )
        assert float(invalid.data["linear_mps"]) == 0.0
    finally:
        run.cleanup()


def test_policy_needing_a_block_the_run_lacks_is_refused():
    layout = load_layout().restricted({"fusion", "rl", "supervisor"})  # no sim: no lidar_scan
    ctx = RoleContext("x", RoleConfig(name="rl", kind="rl"), 0, layout, "realtime", logging.getLogger("t"))
    with pytest.raises(RLRoleError, match="lidar_scan"):
        RLRole(ctx, RLRole.Params(policy="goal_seek_scan"))


def act(policy, target, lidar, velocities=MOVING):
    cmd = policy.act({"target": np.asarray(target, np.float32), "lidar_m": lidar, "velocities": velocities})
    return codec.decode(cmd.action_index), cmd


AZ = -math.pi + np.arange(306) * 2 * math.pi / 306  # beam azimuths, robot frame
CLEAR = np.full(306, 10.0, np.float32)


def test_goal_seek_scan_steers_toward_the_goal_and_sweeps_the_windows():
    assert "goal_seek_scan" in available_policies()
    p = load_policy("goal_seek_scan", dwell_steps=2)
    windows = []
    for _ in range(16):
        a, cmd = act(p, [8.0, 0.0], CLEAR)
        windows.append(cmd.vis_window)
        assert a.speed_mps == 0.7 and a.heading_offset_rad == 0.0
    # one window every 2 steps: center, left, far left, left, center, right, far right, right, center
    assert windows == [2, 3, 3, 4, 4, 3, 3, 2, 2, 1, 1, 0, 0, 1, 1, 2]
    assert windows[1::2] == [*SCAN_WINDOWS[1:], SCAN_WINDOWS[0]]
    a, _ = act(p, [8.0, 2.5], CLEAR)  # goal behind on the left: turn in place toward it
    assert a.speed_mps == 0.0 and a.heading_offset_rad == pytest.approx(5 * math.pi / 6)


def test_goal_seek_scan_steers_around_what_the_lidar_sees():
    p = load_policy("goal_seek_scan")
    # a wall 0.4 m ahead (+-20 deg), the left 0.8 m away: stop; the first free heading is -90 deg
    blocked = CLEAR.copy()
    blocked[np.abs(AZ) < math.radians(20)] = 0.4
    blocked[(AZ > 0.6) & (AZ < 2.0)] = 0.8
    a, _ = act(p, [8.0, 0.0], blocked)
    assert a.speed_mps == 0.0 and a.heading_offset_rad == pytest.approx(-math.pi / 2)
    # a thin post 0.9 m ahead: steer past it by 30 deg toward the goal's side, at medium speed
    post = CLEAR.copy()
    post[np.abs(AZ) < math.radians(5)] = 0.9
    a, _ = act(p, [8.0, 0.05], post)
    assert a.heading_offset_rad == pytest.approx(math.pi / 6) and a.speed_mps == 0.35
    # the goal 0.5 m ahead, a wall 0.8 m ahead: the goal is nearer than the wall, so go straight
    wall = CLEAR.copy()
    wall[np.abs(AZ) < math.radians(40)] = 0.8
    a, _ = act(p, [0.5, 0.0], wall)
    assert a.heading_offset_rad == 0.0 and a.speed_mps == 0.35


def test_goal_seek_scan_backs_up_when_stuck():
    p = load_policy("goal_seek_scan", stuck_steps=10)
    still = np.zeros(2, np.float32)  # commanded forward, the odometry says it does not move
    actions = [act(p, [8.0, 0.0], CLEAR, still)[0] for _ in range(21)]
    assert [a.speed_mps for a in actions[:20]] == [0.7] * 10 + [-0.5] * 10
    assert all(a.heading_offset_rad == 0.0 for a in actions[10:20]), "backing up goes straight"
    # then the detour: aim 90 deg beside the goal (left: both sides are equally free)
    assert actions[20].speed_mps == 0.0 and actions[20].heading_offset_rad == pytest.approx(math.pi / 2)


def test_goal_seek_scan_reaches_goals_in_an_empty_world():
    env = AVSNEnv("inspection", density_scale=0.0, num_pedestrians=0)
    policy = load_policy("goal_seek_scan")
    try:
        obs, info = env.reset(seed=0)
        policy.reset()
        for _ in range(600):
            obs, _, _, _, info = env.step_command(policy.act(policy_inputs(obs, info)))
            if info["truth"]["goals_reached"]:
                break
        assert info["truth"]["goals_reached"] >= 1
    finally:
        env.close()


def test_default_run_is_the_pipeline_driven_by_goal_seek_scan(tmp_path, monkeypatch):
    from avsn.runtime.run_config import default_run_config_path, load_run_config

    config = load_run_config(None)
    assert [r.name for r in config.roles] == [
        "sim",
        "frame_acquisition",
        "attention_inference",
        "fusion",
        "rl",
    ]
    assert config.roles[0].params["world"] == "inspection"
    assert config.roles[-1].params["policy"] == "goal_seek_scan"

    monkeypatch.setenv("AVSN_RUN_DIR", str(tmp_path / "runs"))
    monkeypatch.setenv("AVSN_CACHE_DIR", str(tmp_path / "cache"))  # the fusion role's LUT cache
    run = Run(tmp_path, default_run_config_path(), unique_run_id("default"), "--duration", "60")
    try:
        run.wait_manifest(timeout=30)
        state, action = run.block("robot_state"), run.block("r1_action")

        def moving():
            a, s = action.read(), state.read()
            return (
                a
                and int(a.data["stop_reason"]) == STOP_OK
                and s
                and (abs(float(s.data["velocities"][0])) > 0.05 or abs(float(s.data["velocities"][1])) > 0.05)
            )

        run.wait_for(moving, timeout=60, what="the rover driven by the policy")
        # the attention model answers once its 2 s history is full, and fusion passes it on
        heat = run.block("attention_heatmap")
        run.wait_for(lambda: (h := heat.read()) and h.valid, timeout=30, what="a heatmap")
        obs = run.block("r1_observation")
        run.wait_for(
            lambda: (o := obs.read()) and int(o.data["inputs_fresh"]) & 4,
            timeout=15,
            what="an observation with the heatmap",
        )
        run.wait_for(
            lambda: "rl (policy goal_seek_scan)" in run.stdout(), timeout=15, what="the status table"
        )
        assert "agent" not in run.stdout().lower(), "the scripted policy is never called the agent"
    finally:
        run.cleanup()


def _snapshot(frame_id, data):
    from avsn.runtime.block import Snapshot

    return Snapshot(seq=frame_id + 1, capture_ns=frame_id, publish_ns=frame_id, frame_id=frame_id, valid=True,
                    data=data)  # fmt: skip


def test_rl_resets_the_policy_when_the_sim_episode_changes():
    layout = load_layout()
    ctx = RoleContext(
        "unit", RoleConfig(name="rl", kind="rl"), 0, layout, "realtime", logging.getLogger("rl")
    )
    role = RLRole(ctx, RLRole.Params(policy="random", policy_params={"seed": 0}))
    assert "world_truth" in role.wiring.inputs and "world_truth" in role.wiring.latest
    assert "world_truth" not in role.wiring.required
    resets, written = [], []
    role.policy.reset = lambda: resets.append(len(written))
    role.write = lambda block, data, **kw: written.append((block, data))
    obs = observation_data()
    for k, episode in enumerate([0, 0, 1, 1, 1, 4]):
        truth = _snapshot(k, {"episode": np.int64(episode)})
        role.step({"r1_observation": _snapshot(k, obs), "world_truth": truth})
    role.step({"r1_observation": _snapshot(6, obs), "world_truth": None})  # truth stale: no reset
    # reset before answering frames 2 (episode 0 -> 1) and 5 (1 -> 4), never on the first frame
    assert resets == [2, 5] and len(written) == 7


def test_rl_runs_a_learned_policy_on_its_own_torch_threads():
    import torch

    from avsn.runtime.params_check import RoleParamsError

    with pytest.raises(RoleParamsError, match="threads: expected a positive torch thread count, got 0"):
        RLRole.validate_params(RLRole.Params(policy="random", threads=0))
    ctx = RoleContext(
        "unit", RoleConfig(name="rl", kind="rl"), 0, load_layout(), "realtime", logging.getLogger("rl")
    )
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        RLRole(ctx, RLRole.Params(policy="random", policy_params={"seed": 0})).setup()
        # one thread by default: with two, the policy step stalled whenever the attention model held
        # the other core (r1_action p99 136 ms against 22 ms, docs/benchmarks.md)
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


def test_rl_holds_the_center_window_for_a_fixed_gaze_policy():
    # the Attention ablation in the runtime: the shipped policy still picks pans, the role's
    # commands keep the gaze at the center as the ablation's environment does
    from avsn.agent.shipped import shipped_policy

    ctx = RoleContext(
        "unit", RoleConfig(name="rl", kind="rl"), 0, load_layout(), "realtime", logging.getLogger("rl")
    )
    params = {"checkpoint": str(shipped_policy("Attention")), "seed": 0}
    free = RLRole(ctx, RLRole.Params(policy="dreamer", policy_params=params))
    fixed = RLRole(ctx, RLRole.Params(policy="dreamer", policy_params={**params, "fixed_gaze": True}))

    def drive(role: RLRole) -> list[dict]:
        out: list[dict] = []
        role.write = lambda block, data, **kw: out.append(data)
        for k in range(30):
            role.step({"r1_observation": _snapshot(k, observation_data()), "world_truth": None})
        return out

    held, moved = drive(fixed), drive(free)
    pans = [codec.decode(int(a["action_index"])).pan_i for a in moved]
    assert any(p != codec.PAN_HOLD for p in pans)  # the policy does choose pans ...
    assert all((int(a["vis_window"]), int(a["pan"])) == (2, 0) for a in held)  # ... and they are held
    assert any(int(a["vis_window"]) != 2 for a in moved)  # without the flag they move the gaze
    # the same choices (same seed, same inputs), each with its pan held: the sim charges no pan
    assert [int(a["action_index"]) for a in held] == [codec.hold_pan(int(a["action_index"])) for a in moved]
