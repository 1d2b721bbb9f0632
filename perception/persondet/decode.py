"""Heatmap peaks -> boxes: a 3x3 max-pool keeps the local maxima (CenterNet's NMS), a score
threshold and a top-k cap select them, and each box is read from the size and offset heads."""

from __future__ import annotations

import numpy as np
import torch
from torch.nn import functional as F

from .net import STRIDE


def decode(
    out: dict[str, torch.Tensor], score_threshold: float, max_dets: int = 20, stride: int = STRIDE
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per image: boxes float32 [N,4] in net-input px (x0, y0, x1, y1) and scores float32 [N]."""
    heat = torch.sigmoid(out["heat"][:, 0])  # [B,H,W]
    peaks = heat * (F.max_pool2d(heat[:, None], 3, 1, 1)[:, 0] == heat)
    b, w = heat.shape[0], heat.shape[2]
    results = []
    for i in range(b):
        flat = peaks[i].reshape(-1)
        k = min(max_dets, flat.numel())
        scores, idx = torch.topk(flat, k)
        keep = scores >= score_threshold
        scores, idx = scores[keep], idx[keep]
        iy, ix = idx // w, idx % w
        off = out["offset"][i][:, iy, ix]
        size = torch.exp(out["log_size"][i][:, iy, ix])
        cx, cy = (ix.float() + off[0]) * stride, (iy.float() + off[1]) * stride
        bw, bh = size[0] * stride, size[1] * stride
        boxes = torch.stack([cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2], dim=1)
        results.append((boxes.numpy().astype(np.float32), scores.numpy().astype(np.float32)))
    return results
