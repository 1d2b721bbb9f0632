"""Ground-truth person boxes from the renderer's person mask, and box geometry.

The rule is the ``sim`` detector's (perception/detectors.py): one box per person id, the
bounding rectangle of its visible pixels, as pixel edges (x0, y0, x1, y1).
"""

from __future__ import annotations

import cv2
import numpy as np


def person_boxes(person_id: np.ndarray, min_pixels: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Boxes float32 [N,4], person ids int64 [N] and visible pixel counts int64 [N] of every
    person with at least ``min_pixels`` pixels in ``person_id`` uint8 [S,S]."""
    boxes, ids, pixels = [], [], []
    for person in np.unique(person_id[person_id > 0]):
        mask = (person_id == person).view(np.uint8)
        n = int(np.count_nonzero(mask))
        if n < min_pixels:
            continue
        x, y, w, h = cv2.boundingRect(mask)
        boxes.append((x, y, x + w, y + h))
        ids.append(int(person))
        pixels.append(n)
    return (
        np.asarray(boxes, np.float32).reshape(-1, 4),
        np.asarray(ids, np.int64),
        np.asarray(pixels, np.int64),
    )


def iou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU [N,M] of boxes a [N,4] and b [M,4] (x0, y0, x1, y1)."""
    a = np.asarray(a, np.float64).reshape(-1, 4)
    b = np.asarray(b, np.float64).reshape(-1, 4)
    inter = _intersection(a, b)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    union = area_a[:, None] + area_b[None, :] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


def ioa_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection over the area of a: [N,M], how much of each box a lies inside each box b."""
    a = np.asarray(a, np.float64).reshape(-1, 4)
    b = np.asarray(b, np.float64).reshape(-1, 4)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    return _intersection(a, b) / np.maximum(area_a[:, None], 1e-12)


def _intersection(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w = np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0])
    h = np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1])
    return np.clip(w, 0, None) * np.clip(h, 0, None)
