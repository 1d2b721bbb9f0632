"""What a user of the trainer relies on: the progress line, the device choice, a clean stop on
SIGINT with a checkpoint a rerun continues from, and async collection giving the sync run."""

import json
import os
import signal
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np
import pytest
import torch

from avsn.agent.progress import RateMeter, progress_text
from avsn.agent.train_config import TrainConfig, resolve_device
from avsn.agent.trainer import Trainer
from avsn.checkpoint import seed_everything


def test_progress_text_shows_counters_rates_and_return():
    assert (
        progress_text(12345, 1203, 24.14, 0.8, 3.214) == "env 12,345 (24.1/s) | upd 1,203 (0.80/s) | ret 3.21"
    )
    assert progress_text(0, 0, 0.0, 0.0, None).endswith("| ret -")


def test_rate_meter_uses_the_last_window():
    now = [0.0]
    m = RateMeter(window_s=10.0, clock=lambda: now[0])
    m.add(0, 0)
    for t in range(1, 31):  # 5 env steps and 1 update per second
        now[0] = float(t)
        env_rate, upd_rate = m.add(5 * t, t)
    assert env_rate == pytest.approx(5.0) and upd_rate == pytest.approx(1.0)
    now[0] = 40.0  # then 10 s with nothing: the window forgets the busy past
    env_rate, _ = m.add(150, 30)
    assert env_rate < 5.0


def test_device_choice():
    assert resolve_device("cpu") == torch.device("cpu")
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="no CUDA device"):
            resolve_device("cuda")
    with pytest.raises(ValueError, match="expected auto, cpu or cuda"):
        resolve_device("tpu")


def tiny(tmp_path, **kw) -> TrainConfig:
    base = dict(
        env="CartPole-v1",
        envs=2,
        preset="tiny",
        overrides=["opt.warmup=0"],
        train_ratio=16.0,
        prefill=16,
        replay_size=1000,
        logdir=str(tmp_path),
        progress=False,
        seed=3,
        device="cpu",
    )
    return TrainConfig(**{**base, **kw})


def test_explicit_cpu_device_trains_on_cpu(tmp_path):
    tr = Trainer(tiny(tmp_path))
    for _ in range(20):
        tr.iterate()
    assert tr.grad_steps > 0
    assert {p.device.type for p in tr.agent.parameters()} == {"cpu"}
    tr.close()


def test_async_collection_gives_the_same_run_as_sync(tmp_path):
    runs = {}
    for vector in ("sync", "async"):
        seed_everything(3)
        tr = Trainer(tiny(tmp_path / vector, vector=vector))
        for _ in range(30):
            tr.iterate()
        runs[vector] = (
            tr.replay.data,
            {k: v.clone() for k, v in tr.agent.state_dict().items()},
            tr.grad_steps,
        )
        tr.close()
    (ra, ma, ga), (rb, mb, gb) = runs["sync"], runs["async"]
    assert ga == gb > 0
    for k in ra:
        np.testing.assert_array_equal(ra[k], rb[k], err_msg=k)
    for k in ma:
        assert torch.equal(ma[k], mb[k]), k


def _train_cmd(logdir, steps):
    return [
        sys.executable, "-m", "avsn.train_cli", "agent", "--env", "CartPole-v1", "--preset", "tiny",
        "--envs", "2", "--train-ratio", "16", "--prefill", "16", "--replay-size", "2000", "--log-every", "20",
        "--steps", str(steps), "--logdir", str(logdir), "--no-progress", "--device", "cpu",
    ]  # fmt: skip


def test_sigint_saves_a_checkpoint_and_a_rerun_continues(tmp_path):
    logdir = tmp_path / "run"
    proc = subprocess.Popen(
        _train_cmd(logdir, 100_000), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    metrics = logdir / "metrics.jsonl"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not (
        metrics.exists() and len(metrics.read_text().splitlines()) >= 3
    ):
        time.sleep(0.5)
    assert proc.poll() is None, proc.communicate()[0]
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 0, out
    assert "stopped by SIGINT" in out and "checkpoint saved to" in out, out
    assert "Traceback" not in out, out
    ckpt = torch.load(logdir / "checkpoint.pt", weights_only=False)
    stopped_at = ckpt["counters"]["env_steps"]
    assert stopped_at >= 60 and ckpt["counters"]["grad_steps"] > 0
    assert torch.load(logdir / "policy.pt", weights_only=True)["format"] == "avsn-dreamer-policy"
    # the rerun resumes at the saved counters and continues to its (new) end
    rerun = subprocess.run(
        _train_cmd(logdir, stopped_at + 40), capture_output=True, text=True, timeout=240, env={**os.environ}
    )
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    assert f"resumed from {logdir / 'checkpoint.pt'} at env step {stopped_at}" in rerun.stderr
    final = torch.load(logdir / "checkpoint.pt", weights_only=False)["counters"]
    assert final["env_steps"] >= stopped_at + 40 and final["grad_steps"] > ckpt["counters"]["grad_steps"]
    lines = [json.loads(ln)["env_steps"] for ln in (logdir / "metrics.jsonl").read_text().splitlines()]
    assert lines == sorted(set(lines))  # one history, no duplicated lines after the resume


class GoalEvents(gym.Env):
    """A 10-step episode whose steps 3 and 6 reach a goal and step 9 times one out (AVSN's events)."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2, np.float32), {}

    def step(self, action):
        self.t += 1
        events = {"goal_reached": self.t in (3, 6), "timed_out": self.t == 9}
        return np.zeros(2, np.float32), 0.0, False, self.t >= 10, {"events": events}


def test_metrics_lines_count_goal_attempts_as_they_happen(tmp_path):
    gym.register("avsn-test/GoalEvents-v0", entry_point=GoalEvents)
    try:
        tr = Trainer(tiny(tmp_path, env="avsn-test/GoalEvents-v0", envs=1, policy="random", log_every=5))
        tr.run(until_steps=25)  # events at steps 3, 6, 9, 14, 17, 20, 25 (each autoreset takes a step)
        tr.close()
    finally:
        gym.registry.pop("avsn-test/GoalEvents-v0")
    lines = [json.loads(ln) for ln in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    last = lines[-1]
    assert last["env_steps"] == 25
    assert (last["goal_attempts"], last["goals_reached"]) == (7, 5)


class HalfPerStep(GoalEvents):
    """GoalEvents' 10-step episodes, paying 0.5 on every step."""

    def step(self, action):
        obs, _, term, trunc, info = super().step(action)
        return obs, 0.5, term, trunc, info


def test_metrics_lines_give_the_reward_per_step_since_the_last_line(tmp_path):
    gym.register("avsn-test/HalfPerStep-v0", entry_point=HalfPerStep)
    try:
        tr = Trainer(tiny(tmp_path, env="avsn-test/HalfPerStep-v0", envs=1, policy="random", log_every=5))
        tr.run(until_steps=25)
        tr.close()
    finally:
        gym.registry.pop("avsn-test/HalfPerStep-v0")
    lines = [json.loads(ln) for ln in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    # steps 11 and 22 are the autoresets (no reward): 2.0 of a possible 2.5 in those two intervals
    assert [(ln["env_steps"], ln["reward_per_step"]) for ln in lines] == [
        (5, 0.5), (10, 0.5), (15, 0.4), (20, 0.5), (25, 0.4)
    ]  # fmt: skip


def test_making_async_workers_leaves_the_learners_signals_and_threads_alone():
    from avsn.agent.collect import make_vector_env
    from avsn.agent.progress import StopRequest

    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        with StopRequest() as stop:  # a curriculum switching environments mid-run
            envs = make_vector_env("CartPole-v1", 2, vector="async", worker_threads=1)
            envs.close()
            # gymnasium builds one environment in this process for the spaces: it used to set
            # SIGTERM to "ignore" here, so a run past its first stage could no longer be stopped
            assert signal.getsignal(signal.SIGTERM) == stop._handle
            assert signal.getsignal(signal.SIGINT) == stop._handle
            assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
