"""Peak decoding and the loss functions of the learned detector, on constructed tensors."""

from __future__ import annotations

import math

import numpy as np
import torch

from avsn.perception.persondet.decode import decode
from avsn.perception.persondet.losses import center_focal_loss, masked_l1
from avsn.perception.persondet.targets import make_targets


def constructed_output(grid: int = 32) -> dict[str, torch.Tensor]:
    """One peak at cell (x 5, y 10): offset (0.5, 0.25), size 2 x 6 cells; a weaker neighbour."""
    heat = torch.full((1, 1, grid, grid), -10.0)
    heat[0, 0, 10, 5] = 3.0  # sigmoid 0.9526
    heat[0, 0, 10, 6] = 2.0  # not a local maximum: suppressed by the 3x3 max-pool
    heat[0, 0, 20, 25] = -1.0  # a separate peak below the threshold (sigmoid 0.269)
    log_size = torch.zeros((1, 2, grid, grid))
    log_size[0, :, 10, 5] = torch.tensor([math.log(2.0), math.log(6.0)])
    offset = torch.zeros((1, 2, grid, grid))
    offset[0, :, 10, 5] = torch.tensor([0.5, 0.25])
    return {"heat": heat, "log_size": log_size, "offset": offset}


def test_decode_gives_the_hand_computed_box():
    [(boxes, scores)] = decode(constructed_output(), score_threshold=0.3)
    # center (5.5, 10.25) cells * 4 px = (22, 41); size (8, 24) px
    np.testing.assert_allclose(boxes, [[18.0, 29.0, 26.0, 53.0]], atol=1e-5)
    np.testing.assert_allclose(scores, [1 / (1 + math.exp(-3.0))], atol=1e-6)


def test_decode_threshold_keeps_separate_peaks():
    [(boxes, scores)] = decode(constructed_output(), score_threshold=0.2)
    assert len(boxes) == 2
    np.testing.assert_allclose(sorted(scores), [1 / (1 + math.exp(1.0)), 1 / (1 + math.exp(-3.0))], atol=1e-6)


def test_targets_round_trip_through_decode():
    boxes = np.array([[10.0, 20.0, 22.0, 70.0], [80.0, 40.0, 95.0, 100.0]], np.float32)
    t = make_targets(boxes, grid=32)
    assert t["heat"].max() == 1.0 and int(t["mask"].sum()) == 2
    logit = np.log(np.clip(t["heat"], 1e-6, 1 - 1e-6) / (1 - np.clip(t["heat"], 1e-6, 1 - 1e-6)))
    out = {
        "heat": torch.from_numpy(logit)[None, None],
        "log_size": torch.from_numpy(t["size"])[None],
        "offset": torch.from_numpy(t["offset"])[None],
    }
    [(got, _)] = decode(out, score_threshold=0.99)
    order = np.argsort(got[:, 0])
    np.testing.assert_allclose(got[order], boxes, atol=1e-4)


def test_focal_loss_matches_the_direct_formula():
    gen = torch.Generator().manual_seed(3)
    logits = torch.randn((2, 4, 5), generator=gen) * 2
    target = torch.rand((2, 4, 5), generator=gen) * 0.9
    target[0, 1, 2] = 1.0
    target[1, 3, 4] = 1.0
    total, n_pos = 0.0, 0
    for lg, y in zip(logits.flatten().tolist(), target.flatten().tolist(), strict=True):
        p = 1 / (1 + math.exp(-lg))
        if y == 1.0:
            total += -((1 - p) ** 2) * math.log(p)
            n_pos += 1
        else:
            total += -((1 - y) ** 4) * p**2 * math.log(1 - p)
    expected = total / n_pos
    assert abs(float(center_focal_loss(logits, target)) - expected) < 1e-5


def test_focal_loss_without_peaks_divides_by_one():
    logits = torch.tensor([[0.0]])
    target = torch.tensor([[0.0]])
    # p = 0.5: -(1)^4 * 0.25 * log(0.5)
    assert abs(float(center_focal_loss(logits, target)) - 0.25 * math.log(2)) < 1e-6


def test_masked_l1_averages_only_the_masked_cells():
    pred = torch.zeros((1, 2, 2, 2))
    target = torch.tensor([[[[1.0, 9.0], [9.0, 9.0]], [[3.0, 9.0], [9.0, 9.0]]]])
    mask = torch.tensor([[[1.0, 0.0], [0.0, 0.0]]])
    assert float(masked_l1(pred, target, mask)) == 2.0
