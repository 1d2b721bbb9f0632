"""``avsn-train agent``: a short run on the pixel grid world writes metrics, a checkpoint and a plot."""

import json

import numpy as np
import pytest
import torch

from avsn.agent import train
from avsn.agent.gridworld import PixelGoalGrid
from avsn.train_cli import main as avsn_train


@pytest.fixture(autouse=True)
def one_torch_thread():
    n = torch.get_num_threads()
    yield
    torch.set_num_threads(n)


def test_pixel_grid_world_rewards_and_termination():
    env = PixelGoalGrid()
    obs, _ = env.reset(seed=0)
    assert obs["image"].shape == (32, 32, 3) and obs["image"].dtype.name == "uint8"
    env.agent, env.goal = env.agent * 0, env.agent * 0 + [0, 1]
    _, r, term, trunc, _ = env.step(2)  # left into the wall: stays
    assert (r, term, trunc) == (-0.02, False, False)
    _, r, term, _, _ = env.step(3)  # right onto the goal
    assert (r, term) == (1.0, True)


def test_dense_variant_adds_the_progress_term():
    env = PixelGoalGrid(progress_reward=0.1)
    env.reset(seed=0)
    env.agent, env.goal = np.array([0, 0]), np.array([0, 2])
    _, r, term, _, _ = env.step(3)  # one cell closer: -0.02 + 0.1
    assert r == pytest.approx(0.08) and not term
    _, r, _, _, _ = env.step(2)  # one cell away again
    assert r == pytest.approx(-0.12)
    env.step(3)
    _, r, term, _, _ = env.step(3)  # onto the goal: 1 + 0.1
    assert r == pytest.approx(1.1) and term


def test_cli_trains_resumes_and_plots(tmp_path):
    logdir = tmp_path / "grid"
    args = [
        "agent", "--env", "avsn-agent/PixelGoalGrid-v1", "--preset", "tiny",
        "--set", "enc.mults=[2,4]", "--set", "dec.mults=[2,4]",
        "--envs", "2", "--prefill", "16", "--train-ratio", "8", "--log-every", "16",
        "--replay-size", "2000", "--logdir", str(logdir), "--no-progress",
    ]  # fmt: skip
    assert avsn_train([*args, "--steps", "48"]) == 0
    assert (
        (logdir / "checkpoint.pt").exists()
        and (logdir / "policy.pt").exists()
        and (logdir / "replay.npz").exists()
    )
    assert avsn_train([*args, "--steps", "80"]) == 0  # resumes
    recs = [json.loads(ln) for ln in (logdir / "metrics.jsonl").read_text().splitlines()]
    assert recs[-1]["env_steps"] == 80 and recs[-1]["grad_steps"] > 0
    assert "train/loss/rec/image" in recs[-1] and "fps/grad_steps" in recs[-1]
    from avsn.agent.evaluate import evaluate

    returns = evaluate(str(logdir / "policy.pt"), "avsn-agent/PixelGoalGrid-v1", episodes=2, progress=False)
    assert len(returns) == 2 and all(-0.02 * 40 - 1e-9 <= r <= 1.0 for r in returns)
    out = tmp_path / "curve.png"
    assert train.main(["--plot", str(logdir), "--out", str(out), "--threshold", "0.8"]) == 0
    assert out.stat().st_size > 1000


def test_cli_reports_bad_settings(capsys):
    assert avsn_train(["agent", "--set", "rssm.deterr=3", "--no-progress"]) == 2
    assert "rssm.deterr" in capsys.readouterr().err
