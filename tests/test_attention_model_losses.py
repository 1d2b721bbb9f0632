"""Focal + Dice (eq. 4) and the held-out metrics, on constructed predictions."""

import math

import numpy as np
import pytest
import torch

from avsn.perception.attention import metrics
from avsn.perception.attention.losses import attention_loss, dice_loss, focal_loss
from avsn.perception.attention.targets import occupancy_heatmap


def _soft_targets():
    boxes = [[[40, 50, 70, 120]], [[200, 100, 230, 180], [20, 20, 40, 60]], []]
    return np.stack([occupancy_heatmap(np.array(b, np.float32)) for b in boxes])


def test_perfect_prediction_has_dice_loss_zero_on_soft_targets():
    t = torch.from_numpy(_soft_targets())
    assert float(dice_loss(t, t)) == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(metrics.dice(t.numpy(), t.numpy()), 1.0, atol=1e-9)
    # and anything else is worse: a blurred copy, a shifted copy, an empty map
    blurred = 0.5 * t + 0.25
    shifted = torch.roll(t, 30, dims=2)
    for other in (blurred, shifted, torch.zeros_like(t)):
        assert float(dice_loss(other, t)) > 0.05


def test_dice_loss_by_hand():
    p = torch.tensor([[[0.5, 0.0], [1.0, 0.0]]])
    t = torch.tensor([[[1.0, 0.0], [0.5, 0.5]]])
    # 2 sum(pt) = 2 (0.5 + 0.5) = 2; sum p^2 = 1.25; sum t^2 = 1.5; smooth 1
    expected = 1 - (2 + 1) / (1.25 + 1.5 + 1)
    assert float(dice_loss(p, t)) == pytest.approx(expected)
    assert metrics.dice(p.numpy(), t.numpy())[0] == pytest.approx(1 - expected)


def test_dice_loss_pools_the_batch_so_an_empty_target_does_not_dominate():
    t = torch.zeros(2, 2, 2)
    t[0, 0, 0] = 1.0
    p = torch.zeros(2, 2, 2)
    p[0, 0, 0] = 1.0
    p[1, 1, 1] = 0.5  # a weak false positive on the empty second target
    # pooled: (2 * 1 + 1) / (1 + 0.25 + 1 + 1)
    assert float(dice_loss(p, t)) == pytest.approx(1 - 3 / 3.25)
    # per sample that false positive alone would cost 1 - 1 / 1.25 = 0.2, averaged to 0.1
    assert float(dice_loss(p, t)) < 0.1


def test_focal_loss_matches_the_direct_formula():
    logits = torch.tensor([[[2.0, -1.0], [0.3, -4.0]]])
    target = torch.tensor([[[1.0, 0.2], [0.6, 0.0]]])
    alpha, gamma = 0.25, 2.0
    terms = []
    for x, t in zip(logits.flatten().tolist(), target.flatten().tolist(), strict=True):
        p = 1 / (1 + math.exp(-x))
        ce = -(t * math.log(p) + (1 - t) * math.log(1 - p))
        p_t = p * t + (1 - p) * (1 - t)
        a_t = alpha * t + (1 - alpha) * (1 - t)
        terms.append(a_t * (1 - p_t) ** gamma * ce)
    assert float(focal_loss(logits, target, alpha, gamma)) == pytest.approx(sum(terms) / 4, rel=1e-6)
    # the numpy metric on probabilities is the same function
    probs = torch.sigmoid(logits).numpy()
    assert metrics.focal(probs, target.numpy(), alpha, gamma)[0] == pytest.approx(sum(terms) / 4, rel=1e-5)
    # gamma = 0, alpha = 0.5 is half the binary cross-entropy
    bce = torch.nn.functional.binary_cross_entropy_with_logits(logits, target)
    assert float(focal_loss(logits, target, 0.5, 0.0)) == pytest.approx(0.5 * float(bce), rel=1e-6)


def test_focal_loss_is_finite_for_saturated_logits():
    logits = torch.tensor([[[80.0, -80.0]]], requires_grad=True)
    loss = focal_loss(logits, torch.tensor([[[0.0, 1.0]]]))
    loss.backward()
    assert torch.isfinite(loss) and torch.isfinite(logits.grad).all()


def test_attention_loss_is_focal_plus_dice():
    t = torch.from_numpy(_soft_targets())
    logits = torch.randn_like(t)
    out = attention_loss(logits, t)
    assert float(out["loss"]) == pytest.approx(float(out["focal"] + out["dice"]))


def test_rmse_and_peak_distance_by_hand():
    t = np.zeros((3, 10, 10))
    p = np.zeros((3, 10, 10))
    t[0, 2, 1] = 1.0  # target peak at (row 2, col 1)
    p[0, 5, 5] = 0.9  # predicted peak at (5, 5): 3-4-5 triangle
    t[1, 7, 7] = 1.0
    p[1, 7, 7] = 0.4  # right place
    p[2, 3, 3] = 1.0  # target without a person: no peak distance
    np.testing.assert_allclose(metrics.peak_distance(p, t)[:2], [5.0, 0.0])
    assert np.isnan(metrics.peak_distance(p, t)[2])
    np.testing.assert_allclose(metrics.rmse(p, t)[0], math.sqrt((1 + 0.81) / 100))
    # an all-zero prediction has its argmax at (0, 0)
    assert metrics.peak_distance(np.zeros((1, 10, 10)), t[:1])[0] == pytest.approx(math.hypot(2, 1))

    sums = metrics.MetricSums()
    sums.add(p[:2], t[:2])
    sums.add(p[2:], t[2:])
    s = sums.summary()
    assert s["samples"] == 3 and s["peak_samples"] == 2
    assert s["peak_px_mean"] == pytest.approx(2.5) and s["peak_px_median"] == pytest.approx(2.5)
    assert s["rmse"] == pytest.approx(math.sqrt(((1 + 0.81) + 0.36 + 1) / 300))
    # Dice over the two samples with a person; pooled over all three; per sample over all three
    d = [(0 + 1) / (0.81 + 1 + 1), (2 * 0.4 + 1) / (0.16 + 1 + 1), (0 + 1) / (1 + 0 + 1)]
    assert s["dice"] == pytest.approx((d[0] + d[1]) / 2)
    assert s["dice_all_samples"] == pytest.approx(sum(d) / 3)
    assert s["dice_global"] == pytest.approx((2 * 0.4 + 1) / (0.81 + 0.16 + 1 + 2 + 1))


def test_metrics_take_an_empty_batch():
    empty = np.zeros((0, 8, 8))
    assert metrics.peak_distance(empty, empty).shape == (0,) and metrics.dice(empty, empty).shape == (0,)


def test_metrics_refuse_mismatched_shapes():
    with pytest.raises(ValueError, match=r"\[N,H,W\]"):
        metrics.dice(np.zeros((2, 4, 4)), np.zeros((2, 4, 5)))
