"""The training loop honours train_ratio and stores the reference's step format."""

import numpy as np
import pytest
import torch

from avsn.agent.train_config import Ratio, TrainConfig
from avsn.agent.trainer import Trainer


@pytest.fixture(autouse=True)
def restore_threads():
    n = torch.get_num_threads()
    yield
    torch.set_num_threads(n)


def test_ratio_matches_the_reference_when_ratio():
    r = Ratio(0.25)
    assert r(0) == 1  # the first call fires once (reference behaviour)
    assert r(3) == 0
    assert r(4) == 1
    assert r(100) == 24  # 4 + 24 * 4 = 100
    half = Ratio(0.5)
    assert sum(half(s) for s in range(0, 1001, 4)) - 1 == 500  # 0.5 per step after the first call


def test_train_ratio_is_replayed_steps_per_env_step(tmp_path):
    cfg = TrainConfig(
        env="CartPole-v1",
        envs=4,
        preset="tiny",
        train_ratio=8.0,
        prefill=40,
        replay_size=4000,
        logdir=str(tmp_path),
        progress=False,
    )
    tr = Trainer(cfg)
    for _ in range(60):
        tr.iterate()
    batch_steps = tr.cfg.batch_size * tr.cfg.batch_length  # 4 x 8 = 32
    replayed = tr.grad_steps * batch_steps
    trained_env_steps = tr.env_steps - cfg.prefill
    assert tr.env_steps == 240
    assert abs(replayed / trained_env_steps - cfg.train_ratio) <= batch_steps / trained_env_steps + 1e-9


def test_episode_boundaries_follow_is_last_then_is_first(tmp_path):
    cfg = TrainConfig(
        env="CartPole-v1",
        envs=2,
        preset="tiny",
        policy="random",
        replay_size=2000,
        logdir=str(tmp_path),
        progress=False,
    )
    tr = Trainer(cfg)
    for _ in range(300):
        tr.iterate()
    d = tr.replay.data
    n = tr.replay.filled
    first, last, term, rew = (
        d["is_first"][:, :n],
        d["is_last"][:, :n],
        d["is_terminal"][:, :n],
        d["reward"][:, :n],
    )
    assert first[:, 0].all()
    np.testing.assert_array_equal(first[:, 1:], last[:, :-1])  # every episode end is followed by a start
    assert (rew[first] == 0).all() and (rew[~first] == 1).all()  # CartPole: +1 per step after the reset
    assert (term <= last).all() and term.any()
    assert tr.episodes == int(last[:, :-1].sum()) + int(last[:, -1].sum())
