"""The policy interface: registry, random baseline, Dreamer adapter on dict observations."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from avsn import action_codec as codec
from avsn.agent.dreamer import Dreamer
from avsn.agent.dreamer_config import LATENTS, make_config
from avsn.agent.dreamer_policy import DreamerPolicy
from avsn.agent.policy import Policy, PolicyNotFound, available_policies, load_policy
from avsn.agent.spaces import obs_spec
from avsn.agent.weights import export_policy
from avsn.command import Command, policy_inputs


def test_registry_knows_dreamer_and_random_and_rejects_unknown_names():
    assert {"dreamer", "random"} <= set(available_policies())
    with pytest.raises(PolicyNotFound, match="nav9"):
        load_policy("nav9")


def test_random_policy_covers_the_180_actions_and_keeps_vis_window_in_range():
    pol = load_policy("random", seed=0)
    pol.reset()
    seen = set()
    window = codec.CENTER_WINDOW
    for _ in range(5000):
        cmd = pol.act({})
        seen.add(cmd.action_index)
        assert 0 <= cmd.vis_window <= 4
        assert cmd.vis_window - window == cmd.pan  # pan is the change actually applied
        window = cmd.vis_window
    assert seen == set(range(180))


class _AlwaysLeft(Policy):
    """Full speed straight ahead, panning left at every step."""

    def act(self, inputs):
        return self._command(codec.encode(4, 6, codec.PAN_LEFT))


def test_a_fixed_gaze_policy_keeps_the_center_window_and_the_motion():
    # the Attention ablation outside the environment (the runtime's rl role): a pan does nothing
    free, fixed = _AlwaysLeft(), _AlwaysLeft(fixed_gaze=True)
    assert [free.act({}).vis_window for _ in range(3)] == [3, 4, 4]  # center 2, left to the clip at 4
    for _ in range(3):
        cmd = fixed.act({})
        assert (cmd.linear_mps, cmd.angular_radps, cmd.vis_window, cmd.pan) == (0.7, 0.0, 2, 0)
        assert cmd.action_index == codec.encode(4, 6, codec.PAN_HOLD)  # no pan penalty downstream
    assert fixed.vis_window == codec.CENTER_WINDOW


def test_command_from_action_decodes_through_the_codec():
    cmd = Command.from_action(codec.encode(4, 6, codec.PAN_LEFT), vis_window=4)
    assert (cmd.linear_mps, cmd.angular_radps, cmd.vis_window, cmd.pan) == (0.7, 0.0, 4, 0)  # clipped pan
    cmd = Command.from_action(codec.encode(0, 6, codec.PAN_RIGHT), vis_window=2)
    assert (cmd.linear_mps, cmd.vis_window, cmd.pan) == (-0.5, 1, -1)


def avsn_like_space():
    return gym.spaces.Dict(
        {
            "fused_image": gym.spaces.Box(0, 255, (32, 32, 3), np.uint8),
            "heat_vector": gym.spaces.Box(0, np.inf, (192,), np.float32),
            "vis_window": gym.spaces.Discrete(5),
            "imu": gym.spaces.Box(-np.pi, np.pi, (3,), np.float32),
        }
    )


def test_actor_samples_cover_a_180_way_space():
    torch.manual_seed(0)
    space = avsn_like_space()
    cfg = make_config("tiny", ["enc.mults=[2,3,4]", "dec.mults=[2,3,4]"])
    agent = Dreamer(obs_spec(space), 180, cfg)
    feat = torch.randn(20000, agent.rssm.feat_dim)
    with torch.no_grad():
        actions = agent.policy_dist(feat).sample()
    counts = torch.bincount(actions, minlength=180)
    assert counts.numel() == 180 and (counts > 0).all()
    # near-uniform at initialization (output scale 0.01): every action close to 1/180
    assert counts.max().item() < 3 * 20000 / 180


@pytest.mark.parametrize("latent", LATENTS)
def test_dreamer_policy_from_checkpoint_acts_on_dict_observations(tmp_path, latent):
    torch.manual_seed(0)
    space = avsn_like_space()
    spec = obs_spec(space)
    cfg = make_config("tiny", ["enc.mults=[2,3,4]", "dec.mults=[2,3,4]", f"rssm.latent={latent}"])
    agent = Dreamer(spec, 180, cfg)

    ckpt = export_policy(agent, tmp_path / "policy.pt")
    assert torch.load(ckpt, weights_only=True)["format"] == "avsn-dreamer-policy"
    pol = load_policy("dreamer", checkpoint=str(ckpt))
    assert pol.model.cfg.rssm.latent == latent  # the file carries the choice
    assert set(pol.inputs) == set(space.spaces)
    pol.reset()
    window = codec.CENTER_WINDOW
    for _ in range(20):
        cmd = pol.act(space.sample())
        assert 0 <= cmd.action_index < 180
        act = codec.decode(cmd.action_index)
        assert cmd.linear_mps == act.linear_mps and cmd.angular_radps == act.angular_radps
        assert cmd.vis_window == codec.apply_pan(window, act.pan_i)
        window = cmd.vis_window
    with pytest.raises(KeyError, match="fused_image"):
        pol.act({"imu": np.zeros(3)})


def test_dreamer_policy_state_is_recurrent_and_reset_clears_it():
    torch.manual_seed(0)
    space = gym.spaces.Dict({"x": gym.spaces.Box(-1, 1, (3,), np.float32)})
    agent = Dreamer(obs_spec(space), 2, make_config("tiny"))
    pol = DreamerPolicy(model=agent)
    pol.reset()
    pol.act({"x": np.ones(3, np.float32)})
    deter_after_one = pol.state[0].clone()
    pol.act({"x": np.ones(3, np.float32)})
    assert not torch.equal(pol.state[0], deter_after_one)  # state carries over between steps
    pol.reset()
    assert torch.count_nonzero(pol.state[0]) == 0
    cmd = pol.act({"x": np.ones(3, np.float32)})
    assert cmd.action_index in (0, 1) and cmd.linear_mps == 0.0  # not a rover action space


class _Payload:
    """Unpickling this runs code: a policy file carrying it must be refused, not loaded."""

    def __reduce__(self):
        return (print, ("payload ran",))


def test_a_policy_file_that_carries_code_is_refused(tmp_path, capsys):
    from avsn.errors import CheckpointFormatError

    path = tmp_path / "policy.pt"
    torch.save({"format": "avsn-dreamer-policy", "version": 1, "model": _Payload()}, path)
    with pytest.raises(CheckpointFormatError, match="refused"):
        load_policy("dreamer", checkpoint=str(path))
    assert "payload ran" not in capsys.readouterr().out


def test_dreamer_without_a_checkpoint_names_how_to_get_one():
    from avsn.agent.shipped import shipped_policy
    from avsn.errors import Unavailable

    try:
        path = shipped_policy()
    except Unavailable as e:  # no policy ships yet: the error says which command trains it
        assert "avsn-train curriculum --config configs/curriculum_active_vision.yaml" in str(e)
        with pytest.raises(Unavailable):
            load_policy("dreamer")
    else:  # the shipped policy: it loads with no argument and drives a real observation
        from avsn.envs.env import AVSNEnv

        pol = load_policy("dreamer")
        assert pol.meta is not None and path.name == "active_vision.pt"
        env = AVSNEnv("inspection")
        try:
            obs, info = env.reset(seed=3)
            pol.reset()
            for _ in range(5):
                cmd = pol.act(policy_inputs(obs, info))
                assert isinstance(cmd, Command) and 0 <= cmd.action_index < codec.NUM_ACTIONS
                assert cmd == Command.from_action(cmd.action_index, int(obs["vis_window"]))
                obs, _, _, _, info = env.step(cmd.action_index)
        finally:
            env.close()


@pytest.mark.parametrize(
    "condition, env_kwargs",
    [
        ("YOLO+Depth", {"heat": "none"}),
        ("No Social Nav", {"heat": "attention", "social_reward": False}),
        ("Attention", {"heat": "attention", "fixed_gaze": True}),
    ],
)
def test_a_shipped_ablation_policy_drives_its_condition(condition, env_kwargs):
    # the trained ablations ship beside Active Vision: found by condition name, each drives the
    # environment of its condition to valid commands, from the end of the curriculum
    from avsn.agent.shipped import shipped_policy
    from avsn.envs.env import AVSNEnv

    path = shipped_policy(condition)
    fixed_gaze = env_kwargs.get("fixed_gaze", False)
    pol = load_policy("dreamer", checkpoint=str(path), seed=0, fixed_gaze=fixed_gaze)
    assert pol.meta is not None and pol.meta["stage"] == "construction"
    env = AVSNEnv("construction", **env_kwargs)
    try:
        obs, info = env.reset(seed=5)
        pol.reset()
        for _ in range(5):
            cmd = pol.act(policy_inputs(obs, info))
            assert 0 <= cmd.action_index < codec.NUM_ACTIONS
            meant = Command.from_action(cmd.action_index, int(obs["vis_window"]))
            if fixed_gaze:  # speed and heading are the action's; the gaze stays at the center
                assert (cmd.linear_mps, cmd.angular_radps) == (meant.linear_mps, meant.angular_radps)
                assert (cmd.vis_window, cmd.pan) == (codec.CENTER_WINDOW, 0)
            else:
                assert cmd == meant
            obs, _, _, _, info = env.step_command(cmd)
            assert not fixed_gaze or int(obs["vis_window"]) == codec.CENTER_WINDOW
    finally:
        env.close()
