"""Sobel edge magnitude (paper 3.4, item 3): a cheap structural channel that keeps obstacle
boundaries and traversability-relevant texture at low resolution."""

from __future__ import annotations

import cv2
import numpy as np


def sobel_magnitude(gray01: np.ndarray) -> np.ndarray:
    """|grad| float32 [H,W] of a float32 [0,1] image with 3x3 Sobel kernels.

    A unit step edge gives 4 (the kernels' weight sum), so the range is [0, 4 sqrt 2]; borders
    are reflected (no false edge at the image boundary).
    """
    g = np.asarray(gray01, np.float32)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3, borderType=cv2.BORDER_REFLECT_101)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3, borderType=cv2.BORDER_REFLECT_101)
    return cv2.magnitude(gx, gy)
