"""Uniform sequence replay: consecutive windows, ring wrap-around, save/load, bad input."""

import numpy as np
import pytest

from avsn.agent.replay import Replay, ReplayError
from avsn.agent.spaces import ObsKey

SPEC = {"obs": ObsKey("vector", (2,))}


def step(t: int, envs: int = 2) -> dict:
    return {
        "obs": np.array([[t, e] for e in range(envs)], np.float32),
        "action": np.full(envs, t % 3),
        "reward": np.full(envs, float(t), np.float32),
        "is_first": np.full(envs, t == 0),
        "is_last": np.zeros(envs, bool),
        "is_terminal": np.zeros(envs, bool),
    }


def test_samples_are_consecutive_steps_of_one_stream():
    rp = Replay(SPEC, num_envs=2, capacity=100)
    for t in range(30):
        rp.add(step(t))
    assert len(rp) == 60
    batch = rp.sample(64, 8, np.random.default_rng(0))
    assert batch["obs"].shape == (64, 8, 2)
    t = batch["obs"][..., 0]
    assert np.all(np.diff(t, axis=1) == 1)  # consecutive in time
    assert np.all(batch["obs"][..., 1] == batch["obs"][:, :1, 1])  # one environment per sequence
    np.testing.assert_array_equal(batch["reward"], t)


def test_ring_wraps_and_never_mixes_old_and_new_across_the_write_head():
    rp = Replay(SPEC, num_envs=2, capacity=20)  # 10 slots per stream
    for t in range(27):
        rp.add(step(t))
    batch = rp.sample(500, 5, np.random.default_rng(1))
    t = batch["obs"][..., 0]
    assert t.min() >= 17 and t.max() <= 26  # only the newest 10 steps remain
    assert np.all(np.diff(t, axis=1) == 1)
    starts = set(t[:, 0].astype(int))
    assert starts == set(range(17, 23))  # every valid window is sampled (uniform)


def test_bad_step_raises_and_keeps_stored_data(tmp_path):
    rp = Replay(SPEC, num_envs=2, capacity=20)
    for t in range(5):
        rp.add(step(t))
    bad = step(5)
    bad["obs"] = np.zeros((2, 3), np.float32)
    with pytest.raises(ReplayError, match="obs"):
        rp.add(bad)
    assert rp.filled == 5 and rp.data["obs"][0, 4, 0] == 4
    with pytest.raises(ReplayError, match="need 8"):
        rp.sample(1, 8, np.random.default_rng(0))


def test_save_and_load_round_trip(tmp_path):
    rp = Replay(SPEC, num_envs=2, capacity=20)
    for t in range(13):
        rp.add(step(t))
    rp.save(tmp_path / "r.npz")
    other = Replay(SPEC, num_envs=2, capacity=20)
    other.load(tmp_path / "r.npz")
    assert (other.pos, other.filled) == (rp.pos, rp.filled)
    a = rp.sample(16, 4, np.random.default_rng(3))
    b = other.sample(16, 4, np.random.default_rng(3))
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    wrong = Replay(SPEC, num_envs=2, capacity=40)
    with pytest.raises(ReplayError, match="slots"):
        wrong.load(tmp_path / "r.npz")
    assert wrong.filled == 0


def test_a_replay_larger_than_memory_is_refused_with_the_size_named():
    from avsn.agent.replay import replay_bytes

    avsn_obs = {"fused_image": ObsKey("image", (96, 96, 3)), "heat_vector": ObsKey("vector", (192,))}
    # per step: 27648 image bytes + 768 heat bytes + action 8 + reward 4 + 3 flags
    assert replay_bytes(avsn_obs, 10) == 10 * (27648 + 768 + 8 + 4 + 4)
    with pytest.raises(ReplayError, match=r"capacity=1000000000 steps needs .* GiB.*--replay-size"):
        Replay(avsn_obs, 4, 1_000_000_000)  # 28 TB


def test_a_step_without_is_guided_is_the_agents_and_an_older_replay_loads_with_none_guided(tmp_path):
    rp = Replay(SPEC, num_envs=2, capacity=20)
    for t in range(6):
        rp.add({**step(t), "is_guided": np.array([True, False])} if t % 2 else step(t))
    np.testing.assert_array_equal(rp.data["is_guided"][:, :6], [[0, 1, 0, 1, 0, 1], [0] * 6])
    state = {k: v for k, v in rp.state_dict().items() if k != "data/is_guided"}  # saved before the flag
    np.savez(tmp_path / "old.npz", **state)
    back = Replay(SPEC, num_envs=2, capacity=20)
    back.load(tmp_path / "old.npz")
    assert not back.data["is_guided"].any()
    np.testing.assert_array_equal(back.data["obs"], rp.data["obs"])
