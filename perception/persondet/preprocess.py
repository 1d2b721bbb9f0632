"""The one way a window becomes a net input, shared by training, evaluation and the detector:
resize (bilinear) the square uint8 window to the net's input size; boxes scale by the same
factor (pixel edges, so a box in S px maps to P px by P / S exactly)."""

from __future__ import annotations

import cv2
import numpy as np


def resize_window(rgb: np.ndarray, input_px: int) -> np.ndarray:
    """uint8 [S,S,3] -> uint8 [P,P,3]."""
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[0] != rgb.shape[1]:
        raise ValueError(f"resize_window: need uint8 [S,S,3], got {rgb.dtype} {rgb.shape}")
    if rgb.shape[0] == input_px:
        return rgb
    return cv2.resize(rgb, (input_px, input_px), interpolation=cv2.INTER_LINEAR)
