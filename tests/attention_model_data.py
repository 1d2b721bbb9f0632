"""A tiny synthetic attention dataset for the model's tests, written through the real DatasetWriter:
each episode has one "person" (a bright box on a dark noisy background) walking at constant
velocity; its mask is the box, its heat the occupancy heatmap of the box."""

from __future__ import annotations

import numpy as np
import torch

from avsn.checkpoint import save_atomic
from avsn.perception.attention import weights
from avsn.perception.attention.dataset import EpisodePlan
from avsn.perception.attention.dataset_writer import DatasetWriter
from avsn.perception.attention.frames import box_mask
from avsn.perception.attention.net import AttentionNet, make_config
from avsn.perception.attention.targets import occupancy_heatmap


def person_box(episode: int, f: int) -> np.ndarray:
    """Box [1,4] in 320 px of the walker of ``episode`` in its frame ``f``."""
    vx = (2.0, -1.5, 1.0, -2.5)[episode % 4]
    cx, cy = 160.0 + vx * (f - 25), 120.0 + 25 * (episode % 3)
    return np.array([[cx - 12, cy - 30, cx + 12, cy + 30]], np.float32)


def write_tiny_dataset(root, train_episodes: int = 2, val_episodes: int = 1, frames: int = 46) -> None:
    """Episodes of ``frames`` frames (frames - 40 samples each), train ones first."""
    plan = [
        EpisodePlan(k, "synthetic", k, "train" if k < train_episodes else "val", frames)
        for k in range(train_episodes + val_episodes)
    ]
    w = DatasetWriter.open(root, plan, {"synthetic": True}, target="ellipse", sigma_px=16.0, command="test")
    rng = np.random.default_rng(0)
    for k in range(len(plan)):
        with w.episode() as ep:
            for f in range(frames):
                box = person_box(k, f)
                mask = box_mask(box, window_px=320)
                rgb = rng.integers(0, 60, (320, 320, 3), dtype=np.uint8)
                rgb[mask > 0] = (220, 180, 90)
                ep.add_frame(rgb, mask, occupancy_heatmap(box), box, [k], [1.0])
    w.finalize()


def write_tiny_weights(path, meta: dict | None = None):
    """An untrained ``tiny``-preset weights file (seeded): the real loading and inference path,
    in milliseconds."""
    torch.manual_seed(0)
    return save_atomic(weights.record(AttentionNet(make_config("tiny")), "tiny", meta), path)
