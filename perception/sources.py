"""Frame sources of the ``frame_acquisition`` role besides the simulator: a video file, a cv2 camera.

A source yields RGB fisheye frames of the pipeline's size (640 x 640, the ``fisheye_frame``
block): a frame of another shape is center-cropped to a square and resized, so a real
equidistant 160 deg fisheye camera (or a recording of one) feeds the same LUT bank. Real frames
carry no depth and no person mask; the ``fusion`` role then uses the ``hog`` (or ``onnx-yolo``)
detector and the ``none`` (or ``onnx``) depth.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from avsn import camera_model as cm


class SourceError(RuntimeError):
    """A video file or camera cannot be opened or read."""


def to_fisheye_frame(bgr: np.ndarray, size_px: int = cm.FISHEYE_SIZE_PX) -> np.ndarray:
    """A BGR (cv2) frame -> RGB uint8 [size,size,3]: center-cropped square, resized if needed."""
    h, w = bgr.shape[:2]
    s = min(h, w)
    y0, x0 = (h - s) // 2, (w - s) // 2
    sq = bgr[y0 : y0 + s, x0 : x0 + s]
    if s != size_px:
        sq = cv2.resize(
            sq, (size_px, size_px), interpolation=cv2.INTER_AREA if s > size_px else cv2.INTER_LINEAR
        )
    return cv2.cvtColor(sq, cv2.COLOR_BGR2RGB)


class _CaptureSource:
    """A cv2.VideoCapture behind ``read()``: the next RGB fisheye frame, or None when none comes."""

    cap: cv2.VideoCapture
    index = -1  # frames delivered so far - 1 (fisheye_frame.source_index)

    def _grab(self) -> tuple[bool, np.ndarray | None]:
        return self.cap.read()

    def read(self) -> np.ndarray | None:
        ok, bgr = self._grab()
        if not ok:
            return None
        self.index += 1
        return to_fisheye_frame(bgr)

    def close(self) -> None:
        self.cap.release()


class VideoSource(_CaptureSource):
    """Frames of a video file, in order; at the end it starts over (``loop``) or is exhausted."""

    kind = 1  # fisheye_frame.source_kind

    def __init__(self, path: str | Path, loop: bool = True):
        self.path = Path(path)
        if not self.path.is_file():
            raise SourceError(f"video source: no file {self.path}")
        self.loop = loop
        self.cap = cv2.VideoCapture(str(self.path))
        if not self.cap.isOpened():
            raise SourceError(f"video source: OpenCV cannot open {self.path}")
        self.index = -1

    def _grab(self):
        ok, bgr = self.cap.read()
        if not ok and self.loop and self.index >= 0:
            self.cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
            ok, bgr = self.cap.read()
        return ok, bgr


class CameraSource(_CaptureSource):
    """A cv2 camera by index (V4L2 on Linux)."""

    kind = 2

    def __init__(self, index: int = 0):
        self.cap = cv2.VideoCapture(int(index))
        if not self.cap.isOpened():
            raise SourceError(f"camera source: OpenCV cannot open camera {index}")
        self.index = -1
