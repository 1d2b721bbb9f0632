"""Heatmap prediction with trained attention weights (docs/attention.md; paper 3.3.3, 3.4).

    predictor = HeatmapPredictor.load()                     # the shipped cpu-preset weights
    heat = predictor.predict(rgb, mask)                     # rgb uint8 [T,320,320,3], mask uint8 [T,320,320]
                                                            # -> float32 [320,320] in [0,1]

Frames are oldest first (t-2.0 ... t s, docs/attention.md), as ``frames.model_frame`` and
``frames.box_mask`` make them. Runs under ``torch.no_grad`` in eval mode; it does not change the
caller's torch thread count (one thread is enough for the cpu preset: docs/attention.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from . import weights
from .net import AttentionNet, NetConfig, normalize
from .weights import WeightsError, WeightsNotFoundError

__all__ = ["HeatmapPredictor", "InputError", "WeightsError", "WeightsNotFoundError"]


class InputError(ValueError):
    """rgb or mask handed to predict() do not have the shape or dtype the model takes."""


class HeatmapPredictor:
    def __init__(self, model: AttentionNet, preset: str, source: str = "<memory>", meta: dict | None = None):
        self.model = model.eval()
        self.preset = preset
        self.source = source
        self.meta = dict(meta or {})

    @classmethod
    def load(cls, path: str | Path | None = None, preset: str | None = None) -> HeatmapPredictor:
        """Weights from ``path`` (a weights.pt or checkpoint.pt of ``avsn-train attention``); None
        loads the shipped ``perception/weights/attention_cpu.pt`` and requires the cpu preset.
        Raises WeightsNotFoundError / WeightsError (another format, version or preset)."""
        if path is None:
            path, preset = weights.SHIPPED_PATH, preset or weights.SHIPPED_PRESET
        model, data = weights.load(path, preset)
        return cls(model, data["preset"], str(path), data.get("meta"))

    @property
    def config(self) -> NetConfig:
        return self.model.cfg

    def check_inputs(self, rgb: np.ndarray, mask: np.ndarray) -> None:
        cfg = self.config
        t, px = cfg.frames, cfg.frame_px
        if not isinstance(rgb, np.ndarray) or rgb.dtype != np.uint8 or rgb.shape != (t, px, px, 3):
            raise InputError(
                f"rgb must be uint8 [{t},{px},{px},3] (oldest frame first), got {_describe(rgb)}"
            )
        if not isinstance(mask, np.ndarray) or mask.dtype != np.uint8 or mask.shape != (t, px, px):
            raise InputError(f"mask must be uint8 [{t},{px},{px}] with values 0/1, got {_describe(mask)}")

    @torch.no_grad()
    def predict(self, rgb: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """float32 [320,320] in [0,1]: predicted occupancy 2.0 s after the newest frame."""
        self.check_inputs(rgb, mask)
        rgb_t, mask_t = normalize(torch.from_numpy(rgb[None]), torch.from_numpy(mask[None]))
        return self.model(rgb_t, mask_t)[0].numpy().astype(np.float32, copy=False)


def _describe(x) -> str:
    if isinstance(x, np.ndarray):
        return f"{x.dtype} {list(x.shape)}"
    return type(x).__name__
