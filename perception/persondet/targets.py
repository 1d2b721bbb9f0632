"""CenterNet training targets on the stride-4 grid, from boxes in net-input pixels.

Each person's center heatmap is an elliptical Gaussian (TTFNet, Liu et al. 2019: per-axis
sigma = alpha * box side / 6, so a tall thin person gets a tall thin peak), exactly 1 at the cell
that holds the box center; overlapping persons take the maximum. Size (log of w, h in cells) and
offset (center within its cell) are regressed at that one cell only.
"""

from __future__ import annotations

import numpy as np

from .net import STRIDE

ALPHA = 0.54
MIN_SIGMA_CELLS = 0.5


def center_cell(box: np.ndarray, stride: int = STRIDE) -> tuple[float, float, int, int]:
    """Box center in cells (cx, cy) and its integer cell (ix, iy)."""
    cx = 0.5 * (box[0] + box[2]) / stride
    cy = 0.5 * (box[1] + box[3]) / stride
    return cx, cy, int(np.floor(cx)), int(np.floor(cy))


def make_targets(boxes: np.ndarray, grid: int, stride: int = STRIDE) -> dict[str, np.ndarray]:
    """boxes float [N,4] in input px -> ``heat`` float32 [grid,grid], ``size`` / ``offset`` float32
    [2,grid,grid], ``mask`` float32 [grid,grid] (1 at the regressed cells)."""
    heat = np.zeros((grid, grid), np.float32)
    size = np.zeros((2, grid, grid), np.float32)
    offset = np.zeros((2, grid, grid), np.float32)
    mask = np.zeros((grid, grid), np.float32)
    ys, xs = np.mgrid[0:grid, 0:grid].astype(np.float32)
    for box in np.asarray(boxes, np.float32).reshape(-1, 4):
        w, h = (box[2] - box[0]) / stride, (box[3] - box[1]) / stride
        if w <= 0 or h <= 0:
            continue
        cx, cy, ix, iy = center_cell(box, stride)
        if not (0 <= ix < grid and 0 <= iy < grid):
            continue
        sx, sy = max(ALPHA * w / 6, MIN_SIGMA_CELLS), max(ALPHA * h / 6, MIN_SIGMA_CELLS)
        g = np.exp(-((xs - ix) ** 2) / (2 * sx**2) - (ys - iy) ** 2 / (2 * sy**2))
        np.maximum(heat, g, out=heat)
        heat[iy, ix] = 1.0
        size[:, iy, ix] = (np.log(w), np.log(h))
        offset[:, iy, ix] = (cx - ix, cy - iy)
        mask[iy, ix] = 1.0
    return {"heat": heat, "size": size, "offset": offset, "mask": mask}
