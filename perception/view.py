"""The data perception works on: one rectified (or directly rendered) window, and detections."""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass
class WindowView:
    """One square pinhole window as the camera path delivers it.

    ``depth_m`` is z-depth along the window's optical axis (None when the source has no depth
    sensor, e.g. a video file); ``person_id`` is the renderer's person mask (0 nobody, k = person
    k; None outside simulation).
    """

    rgb: np.ndarray  # uint8 [S,S,3]
    depth_m: np.ndarray | None = None  # float32 [S,S]
    person_id: np.ndarray | None = None  # uint8 [S,S]

    def __post_init__(self):
        h, w = self.rgb.shape[:2]
        if self.rgb.dtype != np.uint8 or self.rgb.ndim != 3 or self.rgb.shape[2] != 3 or h != w:
            raise ValueError(f"WindowView.rgb must be uint8 [S,S,3], got {self.rgb.dtype} {self.rgb.shape}")
        for name in ("depth_m", "person_id"):
            a = getattr(self, name)
            if a is not None and a.shape != (h, w):
                raise ValueError(f"WindowView.{name} must be [{h},{w}] like rgb, got {a.shape}")

    @property
    def size_px(self) -> int:
        return self.rgb.shape[0]


@dataclasses.dataclass
class Detections:
    """Person boxes in window pixels: ``boxes`` float32 [N,4] as (x0, y0, x1, y1), pixel edges
    (a box covering pixels 3..5 is x0 = 3, x1 = 6), ``scores`` float32 [N] in [0, 1]."""

    boxes: np.ndarray
    scores: np.ndarray

    @classmethod
    def empty(cls) -> Detections:
        return cls(np.zeros((0, 4), np.float32), np.zeros(0, np.float32))

    def __len__(self) -> int:
        return len(self.boxes)

    def scaled(self, factor: float) -> Detections:
        return Detections((self.boxes * np.float32(factor)).astype(np.float32), self.scores)
