"""``LearnedDetector``: the trained person detector behind the detector interface, registered as
``"learned"`` (``make_detector("learned")``, ``Perception(detector="learned")``, the
environments' ``detector="learned"``).

It sees only the window's RGB, exactly as from a camera: the window (any square size S, e.g. the
96 px fast path or the 160 px rectified window) is resized to the net input, decoded, and the
boxes are scaled back to the caller's S px window.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ..detectors import Detector
from ..view import Detections, WindowView
from .decode import decode
from .net import normalize
from .preprocess import resize_window
from .weights import load_weights


class LearnedDetector(Detector):
    """``weights``: a weights file (None = the shipped perception/weights/person_detector.pt);
    ``score_threshold``: None = the one stored with the weights. Torch's intra-op threads are the
    process's setting (its entry point sets them; one core is enough at these sizes)."""

    name = "learned"

    def __init__(
        self,
        weights: str | Path | None = None,
        score_threshold: float | None = None,
        max_dets: int = 20,
    ):
        self.model, self.meta = load_weights(weights)
        self.input_px = self.model.cfg.input_px
        self.score_threshold = float(
            self.meta["score_threshold"] if score_threshold is None else score_threshold
        )
        self.max_dets = int(max_dets)

    @torch.no_grad()
    def detect(self, view: WindowView) -> Detections:
        size = view.size_px
        x = normalize(torch.from_numpy(resize_window(view.rgb, self.input_px)[None].copy()))
        boxes, scores = decode(self.model(x), self.score_threshold, self.max_dets)[0]
        if len(boxes) == 0:
            return Detections.empty()
        boxes = np.clip(boxes * np.float32(size / self.input_px), 0, size)
        keep = (boxes[:, 2] - boxes[:, 0] >= 1) & (boxes[:, 3] - boxes[:, 1] >= 1)
        return Detections(boxes[keep].astype(np.float32), scores[keep].astype(np.float32))
