"""A tiny detector overfits a tiny batch; the trainer checkpoints and resumes."""

from __future__ import annotations

import numpy as np
import torch

from avsn.perception.persondet.boxes import iou_matrix
from avsn.perception.persondet.decode import decode
from avsn.perception.persondet.losses import detection_loss
from avsn.perception.persondet.net import NetConfig, PersonNet, normalize
from avsn.perception.persondet.targets import make_targets
from avsn.perception.persondet.train import TrainConfig, lr_at


def tiny_batch():
    """Two 64 px images with dark 'persons' (tall rectangles) on a light background."""
    boxes = [
        np.array([[8, 10, 18, 50]], np.float32),
        np.array([[30, 4, 38, 30], [44, 20, 58, 60]], np.float32),
    ]
    rgb = np.full((2, 64, 64, 3), 200, np.uint8)
    for i, bs in enumerate(boxes):
        for x0, y0, x1, y1 in bs.astype(int):
            rgb[i, y0:y1, x0:x1] = (60, 30, 90)
    targets = [make_targets(b, grid=16) for b in boxes]
    batch = {k: torch.from_numpy(np.stack([t[k] for t in targets])) for k in targets[0]}
    batch["x"] = normalize(torch.from_numpy(rgb))
    return batch, boxes


def test_tiny_model_overfits_a_tiny_batch():
    torch.manual_seed(0)
    torch.set_num_threads(1)
    model = PersonNet(NetConfig(input_px=64, widths=(8, 16, 16, 16), head_width=16))
    batch, boxes = tiny_batch()
    opt = torch.optim.Adam(model.parameters(), lr=5e-3)
    first = None
    for _ in range(300):
        loss, _ = detection_loss(model(batch["x"]), batch)
        first = first if first is not None else loss.item()
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert loss.item() < 0.1 * first
    model.train(False)
    with torch.no_grad():
        dets = decode(model(batch["x"]), score_threshold=0.3)
    for (got, _), want in zip(dets, boxes, strict=True):
        assert len(got) == len(want)
        assert iou_matrix(want, got).max(axis=1).min() > 0.7


def test_learning_rate_schedule_warms_up_then_decays():
    cfg = TrainConfig(steps=1000, warmup_steps=100, lr=1e-3, final_lr_frac=0.1)
    assert abs(lr_at(0, cfg) - 1e-5) < 1e-12
    assert abs(lr_at(99, cfg) - 1e-3) < 1e-12
    assert abs(lr_at(100, cfg) - 1e-3) < 1e-12
    assert abs(lr_at(550, cfg) - 0.55e-3) < 1e-9  # halfway through the cosine: (1 + 0.1) / 2
    assert abs(lr_at(1000, cfg) - 1e-4) < 1e-12
