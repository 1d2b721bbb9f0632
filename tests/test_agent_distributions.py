"""Two-hot, symlog, unimix, Gaussian and KL pieces of DreamerV3 against hand-computed values and torch."""

import math

import pytest
import torch

from avsn.agent.distributions import Categorical, Gaussian, TwoHot, symexp_bins, twohot_encode
from avsn.agent.nets import symexp, symlog
from avsn.agent.returns import kl_free_bits


def test_symlog_symexp_are_inverse_and_match_hand_values():
    x = torch.tensor([-1e6, -123.4, -1.0, -1e-3, 0.0, 1e-3, 0.5, 7.0, 3e4], dtype=torch.float64)
    torch.testing.assert_close(symexp(symlog(x)), x, rtol=1e-12, atol=0)
    torch.testing.assert_close(symlog(symexp(x.clamp(-30, 30))), x.clamp(-30, 30), rtol=1e-12, atol=1e-15)
    # symlog(e - 1) = log(e) = 1; odd symmetry
    assert symlog(torch.tensor(math.e - 1.0)).item() == pytest.approx(1.0)
    assert symlog(torch.tensor(-(math.e - 1.0))).item() == pytest.approx(-1.0)


def test_twohot_hand_example():
    bins = torch.tensor([-1.0, 0.0, 1.0, 2.0])
    enc = twohot_encode(torch.tensor([0.25, 2.0, -1.0, 5.0, -7.0]), bins)
    expected = torch.tensor(
        [
            [0.0, 0.75, 0.25, 0.0],  # 0.25 lies a quarter of the way from bin 0 to bin 1
            [0.0, 0.0, 0.0, 1.0],  # exactly on a bin
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],  # above the range: clipped to the last bin
            [1.0, 0.0, 0.0, 0.0],
        ]
    )
    torch.testing.assert_close(enc, expected)


def test_twohot_round_trip_on_symexp_bins():
    bins = symexp_bins(255).double()
    assert bins.shape == (255,)
    assert bins[127].item() == 0.0 and torch.all(bins == -bins.flip(0))
    assert bins[-1].item() == pytest.approx(math.expm1(20.0))
    targets = torch.tensor([-12345.6, -3.0, -0.01, 0.0, 0.5, 1.0, 7.25, 9e5], dtype=torch.float64)
    enc = twohot_encode(targets, bins)
    torch.testing.assert_close(enc.sum(-1), torch.ones_like(targets))
    assert ((enc > 0).sum(-1) <= 2).all()
    torch.testing.assert_close((enc * bins).sum(-1), targets, rtol=1e-9, atol=1e-12)
    # The head's expected value is the probability-weighted bin mean: logits = log(encoding) decode back.
    head = TwoHot(torch.log(enc.clamp_min(1e-300)), bins)
    torch.testing.assert_close(head.pred(), targets, rtol=1e-9, atol=1e-9)


def test_twohot_zero_logits_predict_exactly_zero_and_loss_is_cross_entropy():
    bins = symexp_bins(255)
    head = TwoHot(torch.zeros(3, 255), bins)
    assert torch.all(head.pred() == 0.0)  # the symmetric sum of the reference
    # uniform prediction: CE to any two-hot target is log(255)
    torch.testing.assert_close(head.loss(torch.tensor([0.0, 3.3, -40.0])), torch.full((3,), math.log(255)))


def test_unimix_probabilities():
    logits = torch.tensor([[50.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
    probs = Categorical(logits, unimix=0.01).probs
    torch.testing.assert_close(
        probs[0], torch.tensor([0.99 + 0.0025, 0.0025, 0.0025, 0.0025]), rtol=1e-5, atol=1e-7
    )
    torch.testing.assert_close(probs[1], torch.full((4,), 0.25))
    assert probs.min() >= 0.01 / 4 - 1e-7  # no class can collapse to zero


def test_straight_through_onehot_has_probability_gradients():
    logits = torch.tensor([[1.0, 2.0, 0.5]], requires_grad=True)
    dist = Categorical(logits)
    sample = dist.onehot_straight_through(torch.tensor([1]))
    torch.testing.assert_close(sample.detach(), torch.tensor([[0.0, 1.0, 0.0]]))
    (sample * torch.tensor([1.0, 2.0, 3.0])).sum().backward()
    p = torch.softmax(logits.detach(), -1)[0]
    w = torch.tensor([1.0, 2.0, 3.0])
    torch.testing.assert_close(logits.grad[0], p * (w - (p * w).sum()))  # d/dlogits of E_p[w]


def test_kl_with_free_bits_on_constructed_distributions():
    p = torch.tensor([0.5, 0.5])
    q_far = torch.tensor([0.9, 0.1])
    kl_far = (p * (p / q_far).log()).sum()  # hand value ~0.5108 nats for one categorical
    dist_p = Categorical(p.log())
    logits_q = q_far.log().clone().requires_grad_(True)
    kl = dist_p.kl(Categorical(logits_q))
    torch.testing.assert_close(kl, kl_far)
    assert kl.item() == pytest.approx(0.5 * math.log(0.5 / 0.9) + 0.5 * math.log(0.5 / 0.1))
    # below the free-bits level (1 nat): clipped to 1 and no gradient
    clipped = kl_free_bits(kl, 1.0)
    assert clipped.item() == 1.0
    clipped.backward()
    assert torch.all(logits_q.grad == 0)
    # four such latents summed: 2.04 nats > 1, passes through unchanged with gradient
    logits_q.grad = None
    total = kl_free_bits(4 * dist_p.kl(Categorical(logits_q)), 1.0)
    torch.testing.assert_close(total, 4 * kl_far)
    total.backward()
    assert logits_q.grad.abs().sum() > 0


def test_both_samplers_draw_the_unimix_probabilities():
    from avsn.agent.distributions import sample_unimix

    torch.manual_seed(0)
    logits = torch.tensor([3.0, 0.0, -2.0, 1.0, -50.0]).expand(200_000, 5)
    probs = Categorical(logits[:1], unimix=0.01).probs[0]
    for draws in (Categorical(logits, unimix=0.01).sample(), sample_unimix(logits, 0.01)):
        freq = torch.bincount(draws, minlength=5).double() / draws.numel()
        # 5 standard errors of a binomial proportion
        tol = 5 * torch.sqrt(probs * (1 - probs) / draws.numel()).double()
        assert torch.all((freq - probs.double()).abs() < tol), (freq, probs)
    assert probs[4] > 0.0019  # the -50 logit keeps its 0.2% unimix share


def test_gaussian_kl_entropy_and_sample_match_torch_distributions():
    from torch.distributions import Normal, kl_divergence

    torch.manual_seed(0)
    a, b = Gaussian(torch.randn(5, 3, 8), 0.1), Gaussian(torch.randn(5, 3, 8), 0.1)
    assert a.mean.shape == a.std.shape == (5, 3, 4) and bool((a.std > 0.1).all())
    want = kl_divergence(Normal(a.mean, a.std), Normal(b.mean, b.std)).sum(-1)
    assert torch.allclose(a.kl(b), want, atol=1e-5)
    assert torch.allclose(a.entropy(), Normal(a.mean, a.std).entropy().sum(-1), atol=1e-5)
    params = torch.zeros(20000, 2, requires_grad=True)  # mean 0, std softplus(0) + 0.1
    z = Gaussian(params, 0.1).rsample()
    assert abs(float(z.detach().std()) - (math.log(2.0) + 0.1)) < 0.01
    z.sum().backward()  # reparameterized: d z / d mean = 1
    assert torch.allclose(params.grad[:, 0], torch.ones(20000))
