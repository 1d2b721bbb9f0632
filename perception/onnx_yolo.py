"""``onnx-yolo``: a user's YOLO ONNX export as the person detector (paper 3.3.3: YOLOv11n).

Expects the Ultralytics export layout of YOLOv8 / YOLO11 (``yolo export format=onnx``): one
NCHW float input (RGB in [0, 1], letterboxed to the model's size with gray 114 padding) and one
output ``[1, 4 + C, N]`` of N candidates, rows (cx, cy, w, h) in input pixels followed by C class
scores. ``layout="v5"`` reads the YOLOv5 layout ``[1, N, 5 + C]`` (objectness before the class
scores; score = objectness x class score). Candidates of ``person_class`` above
``conf_threshold`` go through OpenCV's non-maximum suppression at ``iou_threshold``; boxes come
back in window pixels.
"""

from __future__ import annotations

import cv2
import numpy as np

from .detectors import Detector, nms_xywh
from .onnx_runtime import OnnxModelError, open_session, static_hw
from .view import Detections, WindowView


def letterbox(rgb: np.ndarray, h: int, w: int) -> tuple[np.ndarray, float, float, float]:
    """Resize keeping the aspect ratio and pad to (h, w); returns (image, scale, pad_x, pad_y)."""
    ih, iw = rgb.shape[:2]
    scale = min(h / ih, w / iw)
    nh, nw = round(ih * scale), round(iw * scale)
    out = np.full((h, w, 3), 114, np.uint8)
    py, px = (h - nh) // 2, (w - nw) // 2
    out[py : py + nh, px : px + nw] = cv2.resize(rgb, (nw, nh), interpolation=cv2.INTER_LINEAR)
    return out, scale, float(px), float(py)


def decode_candidates(out: np.ndarray, layout: str, person_class: int) -> tuple[np.ndarray, np.ndarray]:
    """Raw output -> (cx, cy, w, h) [N,4] and person scores [N]."""
    a = np.asarray(out, np.float32)
    if a.ndim == 3:
        a = a[0]
    if a.ndim != 2:
        raise OnnxModelError(f"onnx-yolo: expected an output [1, 4+C, N] or [1, N, 5+C], got {out.shape}")
    if layout == "auto":
        layout = "v8" if a.shape[0] < a.shape[1] else "v5"
    if layout == "v8":
        if a.shape[0] < 5 + person_class:
            raise OnnxModelError(f"onnx-yolo: output {out.shape} has no class {person_class}")
        return a[:4].T, a[4 + person_class]
    if layout == "v5":
        if a.shape[1] < 6 + person_class:
            raise OnnxModelError(f"onnx-yolo: output {out.shape} has no class {person_class}")
        return a[:, :4], a[:, 4] * a[:, 5 + person_class]
    raise OnnxModelError(f"onnx-yolo: layout must be auto, v8 or v5, got {layout!r}")


class OnnxYoloDetector(Detector):
    name = "onnx-yolo"

    def __init__(
        self,
        model: str,
        conf_threshold: float = 0.25,
        iou_threshold: float = 0.45,
        person_class: int = 0,
        layout: str = "auto",
        input_size: int = 640,
        threads: int = 1,
    ):
        self.session = open_session(model, threads)
        self.input_name = self.session.get_inputs()[0].name
        self.h, self.w = static_hw(self.session, input_size)
        self.conf, self.iou = float(conf_threshold), float(iou_threshold)
        self.person_class, self.layout = int(person_class), layout

    def detect(self, view: WindowView) -> Detections:
        img, scale, px, py = letterbox(view.rgb, self.h, self.w)
        x = np.ascontiguousarray(img.transpose(2, 0, 1)[None], dtype=np.float32) * np.float32(1 / 255)
        out = self.session.run(None, {self.input_name: x})[0]
        cxcywh, scores = decode_candidates(out, self.layout, self.person_class)
        keep = scores > self.conf
        if not keep.any():
            return Detections.empty()
        cxcywh, scores = cxcywh[keep], scores[keep]
        xywh = np.concatenate([cxcywh[:, :2] - cxcywh[:, 2:] / 2, cxcywh[:, 2:]], axis=1)
        idx = nms_xywh(xywh, scores, self.iou, self.conf)
        xywh, scores = xywh[idx], scores[idx]
        x0 = (xywh[:, 0] - px) / scale
        y0 = (xywh[:, 1] - py) / scale
        boxes = np.stack([x0, y0, x0 + xywh[:, 2] / scale, y0 + xywh[:, 3] / scale], axis=1)
        boxes = np.clip(boxes, 0, view.size_px)
        return Detections(boxes.astype(np.float32), scores.astype(np.float32))
