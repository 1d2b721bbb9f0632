"""The gymnasium environments: checker, spaces, actions through the codec, info, options, vectors."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import avsn.envs  # noqa: F401  (registers the environments)
from avsn import action_codec as codec
from avsn.command import OBSERVATION_KEYS, SENSOR_KEYS, Command, policy_inputs
from avsn.envs.env import AVSNEnv
from avsn.perception.heat import HeatSourceUnavailable
from avsn.sim.reward import RewardTerms


@pytest.fixture(scope="module")
def env():
    e = AVSNEnv("inspection")
    yield e
    e.close()


def test_registered_ids_and_env_checker():
    for env_id in ("avsn/Inspection-v0", "avsn/Island-v0", "avsn/Construction-v0"):
        assert env_id in gym.registry
    e = gym.make("avsn/Island-v0")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # unbounded Box warnings (velocities, distance)
            check_env(e.unwrapped)
    finally:
        e.close()


def test_observation_and_info_follow_the_contract(env):
    obs, info = env.reset(seed=1)
    assert list(obs) == list(OBSERVATION_KEYS)
    assert env.observation_space.contains(obs)
    assert obs["fused_image"].dtype == np.uint8 and obs["fused_image"].shape == (96, 96, 3)
    assert obs["heat_vector"].shape == (192,) and np.all(obs["heat_vector"] == 0)  # heat="none"
    assert obs["vis_window"] == 2
    assert env.action_space == gym.spaces.Discrete(180)
    obs, reward, terminated, truncated, info = env.step(codec.encode(3, 6, codec.PAN_HOLD))
    assert set(info) == {"sensors", "reward_terms", "truth", "events", "command"}
    assert set(info["sensors"]) == set(SENSOR_KEYS)
    assert info["sensors"]["lidar_m"].shape == (306,) and info["sensors"]["pose"].shape == (6,)
    assert set(info["reward_terms"]) == set(RewardTerms.__dataclass_fields__)
    assert reward == pytest.approx(info["reward_terms"]["total"])
    t = info["truth"]
    assert {"time_s", "step", "episode", "goals_reached", "robot_pose", "goal_xy", "ped_xy", "ped_vel",
            "ped_dist_m", "ped_contact", "blocked"} == set(t)  # fmt: skip
    assert t["ped_xy"].shape == (3, 2) and t["step"] == 1
    assert info["events"] == {"goal_reached": False, "timed_out": False}
    assert info["command"] == {"linear_mps": pytest.approx(0.35), "angular_radps": 0.0, "vis_window": 2,
                               "pan": 0, "action_index": codec.encode(3, 6, codec.PAN_HOLD)}  # fmt: skip
    assert not terminated and not truncated
    inputs = policy_inputs(obs, info)
    assert set(inputs) == set(OBSERVATION_KEYS) | set(SENSOR_KEYS)


def test_pan_moves_one_window_per_step_and_clamps(env):
    env.reset(seed=2)
    windows, penalties = [], []
    for _ in range(4):
        obs, *_, info = env.step(codec.encode(1, 6, codec.PAN_LEFT))
        windows.append(int(obs["vis_window"]))
        penalties.append(info["reward_terms"]["pan"])
    assert windows == [3, 4, 4, 4]
    # paper 3.4: the penalty is for a *chosen* pan, also when the clamp at the end moves nothing
    assert penalties == [pytest.approx(-0.02)] * 4
    for _ in range(6):
        obs, *_ = env.step(codec.encode(1, 6, codec.PAN_RIGHT))
    assert int(obs["vis_window"]) == 0


def test_step_command_for_policies_outside_the_action_space(env):
    env.reset(seed=3)
    obs, _, _, _, info = env.step_command(Command(None, 0.5, -0.3, 1, -1))
    assert int(obs["vis_window"]) == 1
    assert info["command"]["action_index"] == -1
    assert info["command"]["angular_radps"] == pytest.approx(-0.3)
    with pytest.raises(codec.ActionError, match="vis_window"):
        env.step_command(Command(None, 0.0, 0.0, 7, 0))
    with pytest.raises(codec.ActionError):
        env.step(180)


def test_same_seed_same_episode_bit_for_bit(env):
    a = [env.reset(seed=11)[0]] + [env.step(k * 7 % 180)[0] for k in range(5)]
    b = [env.reset(seed=11)[0]] + [env.step(k * 7 % 180)[0] for k in range(5)]
    for x, y in zip(a, b, strict=True):
        assert all(np.array_equal(x[k], y[k]) for k in OBSERVATION_KEYS)


def test_fixed_gaze_holds_the_center_window_without_pan_penalty():
    e = AVSNEnv("inspection", fixed_gaze=True)
    try:
        e.reset(seed=0)
        obs, _, _, _, info = e.step(codec.encode(2, 6, codec.PAN_LEFT))
        assert int(obs["vis_window"]) == 2 and info["command"]["pan"] == 0
        assert info["reward_terms"]["pan"] == 0.0
        assert info["command"]["action_index"] == codec.encode(2, 6, codec.PAN_HOLD)
    finally:
        e.close()


def test_options_reach_the_simulator():
    e = AVSNEnv("island", num_pedestrians=1, density_scale=0.0, mode="eval")
    try:
        _, info = e.reset(seed=0)
        assert info["truth"]["ped_xy"].shape == (1, 2)
        assert e.sim.cfg.episode.mode == "eval"
        assert len(e.sim.layout.circles) + len(e.sim.layout.rects) <= 4  # only the boundary walls remain
    finally:
        e.close()
    with pytest.raises(HeatSourceUnavailable, match="no_such_weights"):
        AVSNEnv("inspection", heat="attention", heat_weights="/nonexistent/no_such_weights.pt")
    with pytest.raises(ValueError, match="camera"):
        AVSNEnv("inspection", camera="stereo")


def test_async_vector_env_with_two_envs():
    vec = gym.vector.AsyncVectorEnv([lambda: gym.make("avsn/Inspection-v0") for _ in range(2)])
    try:
        obs, _ = vec.reset(seed=[0, 1])
        assert obs["fused_image"].shape == (2, 96, 96, 3)
        for _ in range(3):
            obs, reward, *_ = vec.step(np.array([100, 5]))
        assert reward.shape == (2,) and obs["vis_window"].tolist() == [2, 0]  # 100 holds, 5 pans right
        assert not np.array_equal(obs["fused_image"][0], obs["fused_image"][1])
    finally:
        vec.close()


def test_render_returns_the_selected_window():
    e = AVSNEnv("construction", render_mode="rgb_array", fast_window_px=160)
    try:
        e.reset(seed=0)
        e.step(codec.encode(1, 6, codec.PAN_RIGHT))
        frame = e.render()
        assert frame.shape == (160, 160, 3) and frame.dtype == np.uint8 and frame.std() > 1
    finally:
        e.close()
        e.close()  # closing twice is harmless


@pytest.mark.slow
def test_env_checker_on_the_fisheye_path(tmp_path):
    e = AVSNEnv("construction", camera="fisheye", lut_cache_dir=str(tmp_path))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            check_env(e)
    finally:
        e.close()
