"""Person detectors behind one interface: boxes with scores, in window pixels (paper 3.4, item 1).

- ``sim``: boxes from the renderer's person mask (what a perfect detector would report), with
  optional miss and jitter noise to imitate a real detector's errors;
- ``hog``: OpenCV's built-in HOG + linear SVM people detector, for real images without any
  trained weights;
- ``onnx-yolo``: a user's YOLO ONNX export (:mod:`avsn.perception.onnx_yolo`; onnxruntime is the
  optional extra ``avsn[onnx]``);
- ``learned``: the person detector trained on our own renders
  (:mod:`avsn.perception.persondet`).

The names are the table :data:`avsn.registry.DETECTORS`; an implementation is imported on first
use, so this interface module imports none (no torch until ``learned`` is asked for). A user's
own detector is named by its ``"package.module:Class"`` path or added with
:func:`register_detector`.
"""

from __future__ import annotations

import abc
from collections.abc import Callable

import cv2
import numpy as np

from avsn.registry import DETECTORS, UnknownNameError

from .view import Detections, WindowView


class DetectorError(ValueError):
    """A detector name or parameter is unknown, or a view lacks what the detector needs."""


class Detector(abc.ABC):
    name = "detector"

    def reset(self, seed: int | None = None) -> None:  # noqa: B027 (optional hook: most detectors are stateless)
        """A new episode (noise generators restart from ``seed``)."""

    @abc.abstractmethod
    def detect(self, view: WindowView) -> Detections: ...


class SimDetector(Detector):
    """One box per person id visible in the mask (at least ``min_pixels`` pixels).

    Noise (both off by default): each person is missed with probability ``miss_prob``; each box
    edge moves by a normal offset of ``jitter_frac`` times the box's size along that axis; scores
    are then drawn from U(0.5, 1) instead of 1.
    """

    name = "sim"

    def __init__(self, min_pixels: int = 12, miss_prob: float = 0.0, jitter_frac: float = 0.0, seed: int = 0):
        if not 0.0 <= miss_prob <= 1.0:
            raise DetectorError(f"sim detector: miss_prob must be in [0, 1], got {miss_prob}")
        if jitter_frac < 0 or min_pixels < 1:
            raise DetectorError("sim detector: jitter_frac must be >= 0 and min_pixels >= 1")
        self.min_pixels = int(min_pixels)
        self.miss_prob = float(miss_prob)
        self.jitter_frac = float(jitter_frac)
        self.reset(seed)

    @property
    def noisy(self) -> bool:
        return self.miss_prob > 0 or self.jitter_frac > 0

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(np.random.SeedSequence([0 if seed is None else int(seed), 0xDE7]))

    def detect(self, view: WindowView) -> Detections:
        pid = view.person_id
        if pid is None:
            raise DetectorError("the 'sim' detector needs the renderer's person mask; this view has none")
        if not pid.any():
            return Detections.empty()
        boxes, scores = [], []
        size = view.size_px
        for person in np.unique(pid[pid > 0]):
            mask = (pid == person).view(np.uint8)
            if int(np.count_nonzero(mask)) < self.min_pixels:
                continue
            x, y, w, h = cv2.boundingRect(mask)
            box = np.array([x, y, x + w, y + h], np.float64)
            score = 1.0
            if self.noisy:
                if self.rng.random() < self.miss_prob:
                    continue
                box += self.rng.normal(0.0, self.jitter_frac, 4) * np.array([w, h, w, h])
                box = np.clip(box, 0, size)
                if box[2] - box[0] < 1 or box[3] - box[1] < 1:
                    continue
                score = float(self.rng.uniform(0.5, 1.0))
            boxes.append(box)
            scores.append(score)
        if not boxes:
            return Detections.empty()
        return Detections(np.asarray(boxes, np.float32), np.asarray(scores, np.float32))


class HogDetector(Detector):
    """OpenCV's default HOG people detector (Dalal-Triggs, 64x128 window).

    The windows are small (160 px), so the image is upscaled by ``upscale`` first: a person
    must be about 128 / upscale px tall to be found. Scores are the SVM margins through a
    logistic, boxes are merged by non-maximum suppression at ``nms_iou``.
    """

    name = "hog"

    def __init__(
        self,
        upscale: float = 2.0,
        win_stride: int = 8,
        scale: float = 1.05,
        hit_threshold: float = 0.0,
        nms_iou: float = 0.45,
    ):
        if upscale <= 0 or win_stride <= 0 or scale <= 1.0:
            raise DetectorError("hog detector: need upscale > 0, win_stride > 0 and scale > 1")
        self.hog = cv2.HOGDescriptor()
        self.hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
        self.upscale, self.win_stride, self.scale = float(upscale), int(win_stride), float(scale)
        self.hit_threshold, self.nms_iou = float(hit_threshold), float(nms_iou)

    def detect(self, view: WindowView) -> Detections:
        img = view.rgb
        if self.upscale != 1.0:
            img = cv2.resize(img, None, fx=self.upscale, fy=self.upscale, interpolation=cv2.INTER_LINEAR)
        rects, weights = self.hog.detectMultiScale(
            img,
            hitThreshold=self.hit_threshold,
            winStride=(self.win_stride, self.win_stride),
            padding=(8, 8),
            scale=self.scale,
        )
        if len(rects) == 0:
            return Detections.empty()
        rects = np.asarray(rects, np.float32).reshape(-1, 4)
        scores = 1.0 / (1.0 + np.exp(-np.asarray(weights, np.float32).reshape(-1)))
        keep = nms_xywh(rects, scores, self.nms_iou)
        rects, scores = rects[keep], scores[keep]
        boxes = np.concatenate([rects[:, :2], rects[:, :2] + rects[:, 2:]], axis=1) / self.upscale
        return Detections(np.clip(boxes, 0, view.size_px).astype(np.float32), scores.astype(np.float32))


def nms_xywh(rects: np.ndarray, scores: np.ndarray, iou: float, score_threshold: float = 0.0) -> np.ndarray:
    """Indices kept by OpenCV's non-maximum suppression of (x, y, w, h) boxes, best first."""
    if len(rects) == 0:
        return np.zeros(0, np.int64)
    keep = cv2.dnn.NMSBoxes(rects.tolist(), scores.tolist(), score_threshold, iou)
    return np.asarray(keep, np.int64).reshape(-1)


def register_detector(name: str, factory: Callable[..., Detector]) -> None:
    """Add a user's top-level detector class (or factory) to :data:`avsn.registry.DETECTORS`."""
    try:
        DETECTORS.register(name, f"{factory.__module__}:{factory.__qualname__}")
    except ValueError as e:
        raise DetectorError(str(e)) from None


def available_detectors() -> list[str]:
    return list(DETECTORS.names())


def make_detector(name: str, **params) -> Detector:
    """The detector registered as ``name`` (:data:`avsn.registry.DETECTORS`) with its ``params``."""
    try:
        factory = DETECTORS.load(name)
    except UnknownNameError as e:
        raise DetectorError(str(e)) from None
    try:
        return factory(**params)
    except TypeError as e:
        raise DetectorError(f"detector {name!r}: bad parameters {sorted(params)} ({e})") from e


# what ``detector: auto`` means for a frame: the renderer's mask where there is one (sim), else a
# detector that works on camera images
AUTO_WITH_MASK, AUTO_WITHOUT_MASK = "sim", "learned"


def resolve_detector_name(name: str, has_person_mask: bool) -> str:
    if name != "auto":
        return name
    return AUTO_WITH_MASK if has_person_mask else AUTO_WITHOUT_MASK
