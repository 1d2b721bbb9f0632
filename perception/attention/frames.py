"""The one way a center view becomes an attention-model frame (paper 3.1: "all tensors are resized
to 320 x 320"; 3.3.3: detections "converted into binary pedestrian masks").

The dataset generator, the trainer, the environment's ``heat="attention"`` and the
``attention_inference`` role all call these two functions, so the model sees the same pixels in
training and in use. The center window itself is 160 px (avsn/camera_model.py); the upsampling to
320 px adds no detail but keeps the paper's network geometry.
"""

from __future__ import annotations

import cv2
import numpy as np

MODEL_FRAME_PX = 320


def model_frame(rgb: np.ndarray, size_px: int = MODEL_FRAME_PX) -> np.ndarray:
    """uint8 [S,S,3] window -> uint8 [size,size,3], bilinear."""
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"model_frame: rgb must be uint8 [S,S,3], got {rgb.dtype} {rgb.shape}")
    if rgb.shape[0] == size_px and rgb.shape[1] == size_px:
        return rgb.copy()
    return cv2.resize(rgb, (size_px, size_px), interpolation=cv2.INTER_LINEAR)


def box_mask(boxes: np.ndarray, window_px: int, size_px: int = MODEL_FRAME_PX) -> np.ndarray:
    """uint8 [size,size] with 1 inside any box. ``boxes`` float [N,4] (x0, y0, x1, y1) are pixel
    edges in a window of ``window_px`` pixels (perception.view.Detections); they are scaled to
    ``size_px`` and a pixel is inside when its center is."""
    boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
    if window_px <= 0:
        raise ValueError(f"box_mask: window_px must be positive, got {window_px}")
    mask = np.zeros((size_px, size_px), np.uint8)
    scale = size_px / float(window_px)
    for x0, y0, x1, y1 in boxes * scale:
        # pixel i (center i + 0.5) is inside [x0, x1) when x0 <= i + 0.5 < x1
        c0, c1 = int(np.ceil(x0 - 0.5)), int(np.ceil(x1 - 0.5))
        r0, r1 = int(np.ceil(y0 - 0.5)), int(np.ceil(y1 - 0.5))
        mask[max(r0, 0) : max(min(r1, size_px), 0), max(c0, 0) : max(min(c1, size_px), 0)] = 1
    return mask
