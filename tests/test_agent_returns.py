"""Lambda-returns and the percentile return normalizer against hand-computed values."""

import pytest
import torch

from avsn.agent.returns import PercentileNormalizer, lambda_return


def test_lambda_return_hand_example():
    # T = 4 states, rewards arrive with states 1..3; no terminal, no cut.
    rew = torch.tensor([[0.0, 1.0, 2.0, 3.0]])
    val = torch.tensor([[10.0, 20.0, 30.0, 40.0]])
    zeros = torch.zeros_like(rew)
    g, lam = 0.9, 0.5
    ret = lambda_return(zeros, zeros, rew, val, val, g, lam)
    # R2 = r3 + g * V3 = 3 + 36 = 39
    # R1 = r2 + g * ((1 - lam) V2 + lam R2) = 2 + 0.9 * (15 + 19.5) = 33.05
    # R0 = r1 + g * ((1 - lam) V1 + lam R1) = 1 + 0.9 * (10 + 16.525) = 24.8725
    torch.testing.assert_close(ret, torch.tensor([[24.8725, 33.05, 39.0]]))


def test_lambda_return_terminal_and_lambda_extremes():
    rew = torch.tensor([[0.0, 1.0, 1.0, 1.0]])
    val = torch.tensor([[5.0, 5.0, 5.0, 5.0]])
    zeros = torch.zeros_like(rew)
    # lam = 0: one-step TD targets r_{t+1} + g V_{t+1}
    torch.testing.assert_close(lambda_return(zeros, zeros, rew, val, val, 0.5, 0.0), torch.full((1, 3), 3.5))
    # lam = 1: Monte-Carlo with bootstrap at the end: R0 = 1 + .5 + .25 + .125 * 5
    r = lambda_return(zeros, zeros, rew, val, val, 0.5, 1.0)
    assert r[0, 0].item() == pytest.approx(1 + 0.5 + 0.25 + 0.125 * 5)
    # state 2 terminal: nothing after its reward counts
    term = torch.tensor([[0.0, 0.0, 1.0, 0.0]])
    r = lambda_return(zeros, term, rew, val, val, 0.5, 1.0)
    assert r[0, 0].item() == pytest.approx(1 + 0.5 * 1.0)
    assert r[0, 1].item() == pytest.approx(1.0)


def test_lambda_return_rejects_mismatched_shapes():
    a = torch.zeros(2, 5)
    with pytest.raises(ValueError, match="one shape"):
        lambda_return(a, a, a, a, torch.zeros(2, 4), 0.9, 0.9)


def test_percentile_normalizer_on_known_data():
    x = torch.arange(101, dtype=torch.float32)  # 5th percentile 5, 95th 95
    norm = PercentileNormalizer(rate=1.0, limit=1.0)
    lo, scale = norm(x, update=True)
    assert lo.item() == pytest.approx(5.0) and scale.item() == pytest.approx(90.0)
    # EMA with rate 0.01 from zero: after one update lo=0.05, hi=0.95, spread 0.9 < limit -> scale 1
    ema = PercentileNormalizer(rate=0.01, limit=1.0)
    lo, scale = ema(x, update=True)
    assert lo.item() == pytest.approx(0.05) and scale.item() == 1.0
    for _ in range(2000):
        ema.update(x)
    lo, scale = ema.stats()
    assert lo.item() == pytest.approx(5.0, rel=1e-3) and scale.item() == pytest.approx(90.0, rel=1e-3)
    # small returns are never scaled up: spread 0.5 -> scale stays at the limit 1
    small = PercentileNormalizer(rate=1.0, limit=1.0)
    _, scale = small(torch.linspace(0, 0.5, 101), update=True)
    assert scale.item() == 1.0
