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

from avsn.agent import action_codec as codec
from avsn.agent.policy import available_policies, load_policy, policy_inputs
from avsn.agent.role import STOP_INVALID, STOP_OK, STOP_STALE, RLRole, RLRoleError
from avsn.agent.scripted import SCAN_WINDOWS, nearest_heading_index
from avsn.runtime.layout import load_layout
from avsn.runtime.role import RoleContext
from avsn.runtime.run_config import RoleConfig
from avsn.sim.env import AVSNEnv

CONFIG = """
clock: realtime
roles:
  - {name: fusion, kind: fusion}
  - {name: rl, kind: rl, params: {policy: random, policy_params: {seed: 0}}}
"""


def observation(frame_id, block, valid=True):
    data = {
        "fused_image": np.zeros((96, 96, 3), np.uint8),
        "heat_vector": np.zeros(192, np.float32),
        "vis_window": np.int32(2),
        "imu": np.zeros(3, np.float32),
        "target": np.array([5.0, 0.0], np.float32),
        "velocities": np.zeros(2, np.float32),
        "inputs_fresh": np.uint8(1),
    }
    block.write(data if valid else None, frame_id=frame_id, valid=valid)


def test_rl_answers_then_stops_on_stale_and_invalid_observations(tmp_path, monkeypatch):
    monkeypatch.setenv("AVSN_RUN_DIR", str(tmp_path / "runs"))
    config = tmp_path / "run_rl.yaml"
    config.write_text(CONFIG)
    run = Run(tmp_path, config, unique_run_id("rl"), "--except", "fusion", "--duration", "60")
    try:
        run.wait_manifest(timeout=30)
        obs, action = run.block("r1_observation"), run.block("r1_action")
        run.wait_for(lambda: run.block("status_rl").read() is not None, what="rl running")
        for k in range(5):
            observation(k, obs)
            a = run.wait_for(
                lambda k=k: (s := action.read()) is not None and s.data["answered_frame_id"] == k and s,
                what=f"answer to frame {k}",
            )
            assert int(a.data["stop_reason"]) == STOP_OK and 0 <= int(a.data["action_index"]) < 180
            time.sleep(0.05)
        # nothing new for longer than r1_observation's max_age_ms (200 ms): a stop, saying "stale"
        stale = run.wait_for(
            lambda: (s := action.read()) is not None and int(s.data["stop_reason"]) == STOP_STALE and s,
            timeout=5,
            what="the stale stop",
        )
        assert float(stale.data["linear_mps"]) == 0.0 and float(stale.data["angular_radps"]) == 0.0
        observation(5, obs, valid=False)
        invalid = run.wait_for(
            lambda: (s := action.read()) is not None and int(s.data["stop_reason"]) == STOP_INVALID and s,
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


def test_goal_seek_scan_steers_toward_the_goal_and_sweeps_the_windows():
    assert "goal_seek_scan" in available_policies()
    p = load_policy("goal_seek_scan", dwell_steps=2)
    clear = np.full(306, 10.0, np.float32)
    windows = []
    for _ in range(16):
        cmd = p.act({"target": np.array([8.0, 0.0], np.float32), "lidar_m": clear})
        windows.append(cmd.vis_window)
        a = codec.decode(cmd.action_index)
        assert a.speed_mps == 0.7 and a.heading_offset_rad == 0.0
    # one window every 2 steps: center, left, far left, left, center, right, far right, right, center
    assert windows == [2, 3, 3, 4, 4, 3, 3, 2, 2, 1, 1, 0, 0, 1, 1, 2]
    assert windows[1::2] == [*SCAN_WINDOWS[1:], SCAN_WINDOWS[0]]
    # goal behind: turn in place toward it
    a = codec.decode(p.act({"target": np.array([8.0, 2.5], np.float32), "lidar_m": clear}).action_index)
    assert a.speed_mps == 0.0 and a.heading_offset_rad == pytest.approx(5 * math.pi / 6)
    # a wall 0.4 m ahead, open space to the right: stop and turn right
    blocked = clear.copy()
    az = -math.pi + np.arange(306) * 2 * math.pi / 306
    blocked[np.abs(az) < math.radians(20)] = 0.4
    blocked[(az > 0.6) & (az < 2.0)] = 1.0
    a = codec.decode(p.act({"target": np.array([8.0, 0.0], np.float32), "lidar_m": blocked}).action_index)
    assert a.speed_mps == 0.0 and a.heading_offset_rad == pytest.approx(-math.pi / 2)
    assert nearest_heading_index(math.pi - 1e-6) == 0  # +pi wraps to the -pi bin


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
    assert [r.name for r in config.roles] == ["sim", "frame_acquisition", "fusion", "rl"]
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
                a is not None
                and int(a.data["stop_reason"]) == STOP_OK
                and s is not None
                and (abs(float(s.data["velocities"][0])) > 0.05 or abs(float(s.data["velocities"][1])) > 0.05)
            )

        run.wait_for(moving, timeout=60, what="the rover driven by the policy")
        run.wait_for(
            lambda: "rl (policy goal_seek_scan)" in run.stdout(), timeout=15, what="the status table"
        )
        assert "agent" not in run.stdout().lower(), "the scripted policy is never called the agent"
    finally:
        run.cleanup()
