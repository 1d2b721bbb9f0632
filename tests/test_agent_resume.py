"""Checkpoint resume reproduces the continuation of a run bit for bit on CPU."""

import json

import numpy as np
import pytest
import torch

from avsn.agent.train_config import TrainConfig
from avsn.agent.trainer import Trainer


@pytest.fixture(autouse=True)
def one_torch_thread():
    n = torch.get_num_threads()
    yield
    torch.set_num_threads(n)


def config(logdir) -> TrainConfig:
    return TrainConfig(
        env="CartPole-v1",
        envs=2,
        preset="tiny",
        overrides=["opt.warmup=0"],
        train_ratio=16.0,  # batch 4 x 8 = 32 replayed steps per update: one update per 2 env steps
        prefill=16,
        replay_size=1000,
        logdir=str(logdir),
        progress=False,
        seed=3,
    )


def snapshot(tr: Trainer) -> dict:
    out = {f"model/{k}": v.clone() for k, v in tr.agent.state_dict().items()}
    for i, st in enumerate(tr.agent.opt.state.values()):
        out[f"opt/{i}/nu"] = st["nu"].clone()
        out[f"opt/{i}/mu"] = st["mu"].clone()
    return out


def test_resume_reproduces_the_next_updates_bit_for_bit(tmp_path):
    a = Trainer(config(tmp_path))
    for _ in range(25):
        a.iterate()
    assert a.grad_steps > 5
    a.save()
    steps_at_save = (a.env_steps, a.grad_steps)
    for _ in range(3):
        a.iterate()
    assert a.grad_steps > steps_at_save[1]  # the continuation contains updates
    after_a = snapshot(a)

    b = Trainer(config(tmp_path))
    b.load()
    assert (b.env_steps, b.grad_steps) == steps_at_save
    for _ in range(3):
        b.iterate()
    after_b = snapshot(b)
    assert after_a.keys() == after_b.keys()
    for k in after_a:
        assert torch.equal(after_a[k], after_b[k]), k
    assert (a.env_steps, a.grad_steps) == (b.env_steps, b.grad_steps)
    for k in a.replay.data:
        np.testing.assert_array_equal(a.replay.data[k], b.replay.data[k])


def test_run_resumes_from_logdir_and_keeps_one_metrics_history(tmp_path):
    cfg = config(tmp_path)
    cfg.steps, cfg.log_every = 40, 10
    Trainer(cfg).run()
    cfg.steps = 60
    summary = Trainer(cfg).run()
    assert summary["env_steps"] == 60
    lines = [json.loads(ln) for ln in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    steps = [r["env_steps"] for r in lines]
    assert steps == sorted(steps) and len(steps) == len(set(steps))  # no duplicated history
    assert steps[-1] == 60 and any(r["grad_steps"] > 0 for r in lines)


def test_resume_takes_up_a_new_schedule_and_refuses_a_new_network(tmp_path, caplog):
    a = Trainer(config(tmp_path))
    for _ in range(12):
        a.iterate()
    a.save()

    cfg = config(tmp_path)
    cfg.overrides = ["opt.warmup=50", "opt.lr=2.5e-4", "batch_length=4", "imag_last=2"]
    b = Trainer(cfg)
    with caplog.at_level("WARNING", logger="avsn.agent"):
        b.load()
    assert (b.env_steps, b.grad_steps) == (a.env_steps, a.grad_steps)
    # the saved optimizer state is kept, its schedule is the new config's
    assert all(g["lr"] == 2.5e-4 and g["warmup"] == 50 for g in b.agent.opt.param_groups)
    st_a, st_b = list(a.agent.opt.state.values()), list(b.agent.opt.state.values())
    assert all(torch.equal(x["nu"], y["nu"]) for x, y in zip(st_a, st_b, strict=True))
    said = caplog.text
    assert "opt.lr = 0.00025" in said and "batch_length = 4" in said and "imag_last = 2" in said
    steps = b.grad_steps
    for _ in range(4):
        b.iterate()
    assert b.grad_steps > steps  # it trains on at the new batch length

    cfg = config(tmp_path)
    cfg.overrides = ["opt.warmup=0", "rssm.deter=48"]
    with pytest.raises(ValueError, match=r"rssm\.deter: 16 there, 48 here"):
        Trainer(cfg).load()


def test_resume_regroups_the_optimizer_when_a_group_rate_appears(tmp_path):
    cfg = config(tmp_path)
    cfg.overrides = ["opt.warmup=0", "opt.ac_lr=3.0e-5"]  # two groups: world model, actor + critic
    a = Trainer(cfg)
    for _ in range(12):
        a.iterate()
    a.save()
    saved = {
        n: a.agent.opt.state[p]["nu"].clone() for n, p in a.agent.named_parameters() if p in a.agent.opt.state
    }

    cfg = config(tmp_path)
    cfg.overrides = ["opt.warmup=0", "opt.ac_lr=3.0e-5", "opt.reward_lr=1.0e-3"]  # the reward head apart
    b = Trainer(cfg)
    b.load()
    groups = b.agent.opt.param_groups
    assert [g["lr"] for g in groups] == [b.cfg.opt.lr, 1.0e-3, 3.0e-5]  # world model, reward, actor-critic
    reward_params = {id(p) for p in b.agent.reward.parameters()}
    assert {id(p) for p in groups[1]["params"]} == reward_params
    assert all(g["count"] == a.grad_steps for g in groups)  # the warmup clock carries over
    for n, p in b.agent.named_parameters():  # every parameter's moments followed it by name
        if n in saved:
            assert torch.equal(b.agent.opt.state[p]["nu"], saved[n]), n
    steps = b.grad_steps
    for _ in range(4):
        b.iterate()
    assert b.grad_steps > steps
