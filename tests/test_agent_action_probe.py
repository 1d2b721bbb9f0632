"""The action probe: its groups, the replay's per-group means against a hand-made replay, and a
run folder end to end."""

import numpy as np

from avsn import action_codec
from avsn.agent.action_probe import (
    action_groups,
    main,
    posterior,
    posterior_reads,
    probe,
    replay_means,
    replay_windows,
)
from avsn.agent.train_config import TrainConfig
from avsn.agent.trainer import Trainer


def test_avsn_actions_group_by_speed_heading_and_pan():
    g = action_groups(180)
    assert [np.bincount(g[k]).tolist() for k in ("speed_i", "heading_i", "pan_i")] == [
        [36] * 5,
        [15] * 12,
        [60] * 3,
    ]
    i = action_codec.encode(3, 7, 2)
    assert (g["speed_i"][i], g["heading_i"][i], g["pan_i"][i]) == (3, 7, 2)
    assert list(action_groups(2)) == ["action"] and list(action_groups(2)["action"]) == [0, 1]


def test_replay_means_pair_each_reward_with_the_action_before_it(tmp_path):
    # one environment: actions 0,1,0,1,... rewards 10 after a 0 and 20 after a 1; step 4 is a reset
    action = np.array([[0, 1, 0, 1, 0, 1]])
    reward = np.array([[0.0, 10.0, 20.0, 10.0, 99.0, 10.0]])
    first = np.array([[True, False, False, False, True, False]])
    path = tmp_path / "replay.npz"
    np.savez(
        path, **{"data/reward": reward, "data/action": action, "data/is_first": first}, filled=np.array(6)
    )
    assert replay_means(path, {"action": np.arange(2)}) == {"action": [10.0, 20.0]}


def test_probe_of_a_run_folder(tmp_path, capsys):
    cfg = TrainConfig(env="CartPole-v1", envs=2, preset="tiny", train_ratio=16.0, prefill=16,
                      replay_size=500, logdir=str(tmp_path), progress=False, log_every=20)  # fmt: skip
    tr = Trainer(cfg)
    tr.run(until_steps=40)
    tr.close()
    res = probe(tmp_path)
    assert res["env_steps"] == 40 and len(res["predicted_reward_std_across_actions"]) == 2
    assert len(res["predicted_by_group"]["action"]) == 2
    assert res["replay_by_group"]["action"] == [1.0, 1.0]  # CartPole pays 1 per step
    assert main([str(tmp_path)]) == 0 and "std across actions" in capsys.readouterr().out
    assert main([str(tmp_path / "nope")]) == 2


def test_replay_windows_follow_time_order_across_the_rings_wrap(tmp_path):
    # one stream of 6 slots, wrapped: the oldest step is at pos 4, so time order is slots 4,5,0,1,2,3
    step = np.array([[2, 3, 4, 5, 0, 1]])  # the time index stored in each slot
    path = tmp_path / "replay.npz"
    np.savez(path, **{"data/step": step}, pos=np.array(4), filled=np.array(6), slots=np.array(6))
    win = replay_windows(path, 50, 3, np.random.default_rng(0))["step"]
    assert win.shape == (50, 3) and (np.diff(win, axis=1) == 1).all()  # consecutive in time


def test_posterior_reads_score_the_reward_against_the_observation(tmp_path):
    cfg = TrainConfig(env="CartPole-v1", envs=2, preset="tiny", train_ratio=16.0, prefill=16,
                      replay_size=500, logdir=str(tmp_path), progress=False, log_every=20)  # fmt: skip
    tr = Trainer(cfg)
    tr.run(until_steps=40)
    tr.close()
    batch = replay_windows(tmp_path / "replay.npz", 8, 8, np.random.default_rng(1))
    (key,) = tr.agent.spec  # CartPole's one vector
    # a reward that is exactly a spin penalty on the observation: -2 |x_3| (x_3: pole angular velocity)
    batch["reward"] = (-2.0 * np.abs(batch[key][..., 3])).astype(np.float32)
    reads = posterior_reads(tr.agent, batch, *posterior(tr.agent, batch))
    assert reads["sequences"] == [8, 8] and set(reads["keys"]) == {key}
    # symlog(x) and |symlog(x)| are nearly x and |x| for these small values: the fit is close to exact
    assert reads["reward_linear_in_observation_r2"] > 0.95
    assert reads["reward_head_r2"] < 0.5  # 40 env steps of training have not learned it


def test_steering_sorts_the_replays_turns_by_the_goals_side():
    import torch

    from avsn.agent.action_probe import steering
    from avsn.agent.dreamer import Dreamer
    from avsn.agent.dreamer_config import make_config
    from avsn.agent.spaces import ObsKey

    torch.manual_seed(0)
    agent = Dreamer({"target": ObsKey("vector", (2,))}, 180, make_config("tiny"))
    b, t = 2, 12
    toward = action_codec.encode(4, 9, 1)  # +90 deg: counter-clockwise, the goal's side (bearing +1)
    away = action_codec.encode(4, 3, 1)  # -90 deg
    ahead = action_codec.encode(4, 6, 1)
    action = np.full((b, t), ahead)
    action[:, [0, 6]], action[:, [3, 9]] = toward, away
    reward = np.zeros((b, t), np.float32)
    reward[:, [1, 2, 7, 8]], reward[:, [4, 5, 10, 11]] = 1.0, -1.0  # the two steps after each turn
    batch = {
        "target": np.tile(np.array([5.0, 1.0], np.float32), (b, t, 1)),  # 5 m away, 1 rad to the left
        "action": action,
        "reward": reward,
        "is_first": np.zeros((b, t), bool),
        "is_last": np.zeros((b, t), bool),
        "is_terminal": np.zeros((b, t), bool),
    }
    batch["is_first"][:, 0] = True
    _, deter, stoch = posterior(agent, batch)
    st = steering(agent, batch, deter, stoch)
    assert st["states"] == b * t  # every state has its goal 1 rad off the nose
    assert (st["replay_turns_toward"], st["replay_turns_away"]) == (2 * b, 2 * b)
    assert (st["replay_reward_2_steps_after_toward"], st["replay_reward_2_steps_after_away"]) == (2.0, -2.0)
    assert set(st["model_by_turn_deg"]) == {"30", "60", "90", "120", "150"}
    assert 0.0 <= st["model_share_of_states_preferring_toward"] <= 1.0
    assert st["critic_value_goal_facing"] is None and st["critic_value_goal_off"] is not None
