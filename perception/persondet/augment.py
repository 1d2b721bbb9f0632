"""Training-time augmentation: horizontal flips and photometric changes (brightness, contrast,
gamma, per-channel color gains, sensor noise), so lighting the renders do not show is covered."""

from __future__ import annotations

import dataclasses

import numpy as np
import torch


@dataclasses.dataclass(frozen=True)
class PhotometricConfig:
    prob: float = 0.8  # share of images that get the color changes below
    brightness: float = 0.25  # additive, in units of full scale
    contrast: tuple[float, float] = (0.6, 1.4)
    gamma: tuple[float, float] = (0.6, 1.6)
    color_gain: float = 0.15  # per-channel multiplicative, 1 +- this
    noise_std: float = 0.03  # max std of additive Gaussian noise (full scale 1)


def flip_boxes(boxes: np.ndarray, size_px: int) -> np.ndarray:
    """Boxes [N,4] of an image mirrored left-right."""
    out = boxes.copy()
    out[:, 0], out[:, 2] = size_px - boxes[:, 2], size_px - boxes[:, 0]
    return out


def photometric(rgb: torch.Tensor, cfg: PhotometricConfig, gen: torch.Generator) -> torch.Tensor:
    """uint8 [B,H,W,3] -> float [B,H,W,3] in [0,255] with random photometric changes per image."""
    x = rgb.float() / 255.0
    b = x.shape[0]

    def u(lo, hi, *shape):
        return lo + (hi - lo) * torch.rand((b, *shape), generator=gen)

    on = (torch.rand(b, generator=gen) < cfg.prob).float().view(b, 1, 1, 1)
    gamma = u(*cfg.gamma, 1, 1, 1)
    gain = u(1 - cfg.color_gain, 1 + cfg.color_gain, 1, 1, 3)
    contrast = u(*cfg.contrast, 1, 1, 1)
    bright = u(-cfg.brightness, cfg.brightness, 1, 1, 1)
    y = x.clamp(1e-4, 1.0) ** gamma * gain
    mean = y.mean(dim=(1, 2, 3), keepdim=True)
    y = (y - mean) * contrast + mean + bright
    y = y + torch.randn(y.shape, generator=gen) * u(0, cfg.noise_std, 1, 1, 1)
    y = on * y.clamp(0, 1) + (1 - on) * x
    return y * 255.0
