"""Occupancy heatmaps: the attention model's targets (paper 3.1, eq. (1); 3.2, "training targets").

A person detected in a frame becomes a Gaussian bump at its box centroid; the heatmap is the
maximum over persons. Two forms:

- ``"ellipse"`` (paper 3.2): axis-aligned elliptical Gaussian with per-axis standard deviations
  scaled by the box size, sigma_x = ELLIPSE_SIGMA_PER_SIZE * width and
  sigma_y = ELLIPSE_SIGMA_PER_SIZE * height (0.25: the box spans +-2 sigma, so about 95 % of each
  axis' mass lies inside the box), floored at MIN_SIGMA_PX so a distant person stays visible;
- ``"isotropic"`` (paper 3.1, eq. (1)): one sigma (16 px) for everybody.

Every bump is exp(-d^2 / 2 sigma^2), 1 at its centroid, so the map is in [0, 1] with value 1 at
every centroid: that is our reading of "normalized to [0, 1]" (dividing by the map's maximum would
do the same up to the half-pixel sampling offset, and nothing when nobody is there).
Coordinates are pixel edges (perception.view.Detections): pixel i has its center at i + 0.5.
"""

from __future__ import annotations

import numpy as np

from .frames import MODEL_FRAME_PX

TARGET_FORMS = ("ellipse", "isotropic")
SIGMA_PX = 16.0  # eq. (1)
ELLIPSE_SIGMA_PER_SIZE = 0.25
MIN_SIGMA_PX = 2.0


class TargetError(ValueError):
    """A target form or its parameters are not what occupancy_heatmap accepts."""


def box_sigmas(boxes: np.ndarray, form: str = "ellipse", sigma_px: float = SIGMA_PX) -> np.ndarray:
    """Per-box (sigma_x, sigma_y) [N,2] in pixels for ``form``."""
    boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
    if form == "isotropic":
        return np.full((len(boxes), 2), float(sigma_px))
    if form == "ellipse":
        size = np.stack([boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1]], axis=1)
        return np.maximum(ELLIPSE_SIGMA_PER_SIZE * np.abs(size), MIN_SIGMA_PX)
    raise TargetError(f"target form must be one of {TARGET_FORMS}, got {form!r}")


def gaussian_heatmap(
    centers_xy: np.ndarray, sigmas_xy: np.ndarray, size_px: int = MODEL_FRAME_PX
) -> np.ndarray:
    """float32 [size,size]: max over k of exp(-(dx/sx)^2/2 - (dy/sy)^2/2) around centers [K,2]."""
    centers_xy = np.asarray(centers_xy, np.float64).reshape(-1, 2)
    sigmas_xy = np.asarray(sigmas_xy, np.float64).reshape(-1, 2)
    if len(centers_xy) != len(sigmas_xy):
        raise TargetError(f"{len(centers_xy)} centers but {len(sigmas_xy)} sigmas")
    if (sigmas_xy <= 0).any():
        raise TargetError(f"sigmas must be positive, got {sigmas_xy.min()}")
    grid = np.arange(size_px, dtype=np.float64) + 0.5  # pixel centers
    heat = np.zeros((size_px, size_px), np.float64)
    for (cx, cy), (sx, sy) in zip(centers_xy, sigmas_xy, strict=True):
        # axis-aligned Gaussian = outer product of two 1-D Gaussians: 2 x 320 exps instead of 320^2
        gx = np.exp(-0.5 * ((grid - cx) / sx) ** 2)
        gy = np.exp(-0.5 * ((grid - cy) / sy) ** 2)
        np.maximum(heat, gy[:, None] * gx[None, :], out=heat)
    return heat.astype(np.float32)


def occupancy_heatmap(
    boxes: np.ndarray, form: str = "ellipse", sigma_px: float = SIGMA_PX, size_px: int = MODEL_FRAME_PX
) -> np.ndarray:
    """float32 [size,size] in [0, 1]: one Gaussian per box (x0, y0, x1, y1) [N,4] in ``size_px``
    pixel coordinates, at the box centroid, max over boxes; zeros when there is no box."""
    boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
    sigmas = box_sigmas(boxes, form, sigma_px)
    centers = np.stack([(boxes[:, 0] + boxes[:, 2]) / 2, (boxes[:, 1] + boxes[:, 3]) / 2], axis=1)
    return gaussian_heatmap(centers, sigmas, size_px)
