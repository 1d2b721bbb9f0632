"""Center view in, predicted occupancy out: the attention model as a heat source (paper 3.2-3.4).

:class:`AttentionHeat` is the one piece of code between a center-view frame and the heatmap the
fusion reads; the environment's ``heat="attention"`` and the ``attention_inference`` role both
call it. Each frame is detected (person boxes -> binary mask, paper 3.3.3), turned into a model
frame and pushed into a :class:`FrameHistory`; the model runs on an absolute schedule of its
period once the history is full, and its 320x320 heatmap is kept, with its 96x96 area-average for
the fused image and the 192-D density.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..detectors import Detector
from ..fusion import FUSED_SIZE_PX, heat_vector
from ..view import WindowView
from .frames import box_mask, model_frame
from .history import PAST_OFFSETS_S, FrameHistory


def heatmap_96(heatmap: np.ndarray) -> np.ndarray:
    """float32 [320,320] -> float32 [96,96] (area average, so a blob keeps its mass per area)."""
    return cv2.resize(
        np.asarray(heatmap, np.float32), (FUSED_SIZE_PX, FUSED_SIZE_PX), interpolation=cv2.INTER_AREA
    )


class AttentionHeat:
    """``predictor``: anything with ``predict(rgb [T,320,320,3] uint8, mask [T,320,320] uint8) ->
    float32 [320,320]`` (:class:`avsn.perception.attention.inference.HeatmapPredictor`).
    ``period_s``: the model's period on an absolute schedule (0: on every frame)."""

    def __init__(
        self,
        predictor,
        detector: Detector,
        period_s: float = 0.2,
        offsets_s=PAST_OFFSETS_S,
        tolerance_s: float = 0.075,
    ):
        if period_s < 0:
            raise ValueError(f"period_s must be >= 0, got {period_s}")
        self.predictor = predictor
        self.detector = detector
        self.period_s = float(period_s)
        self.history = FrameHistory(offsets_s, tolerance_s)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """A new episode: the history restarts (frames from before a respawn say nothing about now)."""
        self.history.clear()
        self.detector.reset(seed)
        self.heatmap: np.ndarray | None = None  # float32 [320,320], the latest prediction
        self.heatmap96: np.ndarray | None = None  # float32 [96,96]
        self.pick = None  # the HistoryPick the latest prediction saw
        self._next_run_s: float | None = None  # the model's schedule (None: at the next full history)

    def push(self, time_s: float, view: WindowView, tag=None) -> None:
        """One center-view frame (``view`` is window 2, at any size) taken at ``time_s``."""
        newest = self.history.newest_time_s
        if newest is not None and time_s <= newest:
            self.reset()  # the clock went back: a new episode or a restarted source
        boxes = self.detector.detect(view).boxes
        self.history.push(time_s, model_frame(view.rgb), box_mask(boxes, view.size_px), tag)

    def due(self, time_s: float) -> bool:
        return self._next_run_s is None or time_s >= self._next_run_s - 1e-9

    def update(self, time_s: float, view: WindowView, tag=None) -> bool:
        """Push the frame and run the model if due and the history is full; True when it ran."""
        self.push(time_s, view, tag)
        if not self.due(time_s):
            return False
        pick = self.history.select()
        if pick is None:
            return False
        self.heatmap = np.asarray(self.predictor.predict(pick.rgb, pick.mask), np.float32)
        self.heatmap96 = heatmap_96(self.heatmap)
        self.pick = pick
        # an absolute schedule, so that frames a little early or late do not cost a run: with 10 Hz
        # frames the model keeps 5 Hz on average; after a stall it restarts instead of bursting
        nxt = (self._next_run_s if self._next_run_s is not None else time_s) + self.period_s
        self._next_run_s = nxt if nxt > time_s else time_s + self.period_s
        return True

    @property
    def density(self) -> np.ndarray:
        """The 192-D heat vector of the latest heatmap (zeros before the first)."""
        return heat_vector(self.heatmap96)
