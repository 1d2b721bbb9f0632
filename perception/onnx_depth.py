"""``onnx`` depth: a user's monocular depth model (e.g. a Depth Anything V2 ONNX export).

Input: NCHW float RGB, resized to the model's input size (``input_size`` when the graph's size is
dynamic; Depth Anything V2 uses multiples of 14, 518 by default) and normalized with the ImageNet
mean and std. Output ``[1, H, W]`` or ``[1, 1, H, W]``, resized back to the window bilinearly:
- ``output="metric"`` (the Depth Anything V2 metric models): metres as they are;
- ``output="disparity"`` (the relative models, affine-invariant inverse depth): metres as
  ``disparity_scale / max(disparity, eps)``, a user-set scale (relative depth has no metric
  scale; calibrate it once against a known distance).
"""

from __future__ import annotations

import cv2
import numpy as np

from .depth import DepthError, DepthSource
from .onnx_runtime import OnnxModelError, open_session, static_hw
from .view import WindowView

IMAGENET_MEAN = np.array([0.485, 0.456, 0.406], np.float32)
IMAGENET_STD = np.array([0.229, 0.224, 0.225], np.float32)


class OnnxDepth(DepthSource):
    name = "onnx"

    def __init__(
        self,
        model: str,
        output: str = "metric",
        disparity_scale: float = 1.0,
        input_size: int = 518,
        threads: int = 1,
    ):
        if output not in ("metric", "disparity"):
            raise DepthError(f"onnx depth: output must be 'metric' or 'disparity', got {output!r}")
        self.session = open_session(model, threads)
        self.input_name = self.session.get_inputs()[0].name
        self.h, self.w = static_hw(self.session, input_size)
        self.output, self.disparity_scale = output, float(disparity_scale)

    def depth_m(self, view: WindowView) -> np.ndarray:
        img = cv2.resize(view.rgb, (self.w, self.h), interpolation=cv2.INTER_LINEAR).astype(np.float32)
        x = ((img * np.float32(1 / 255) - IMAGENET_MEAN) / IMAGENET_STD).transpose(2, 0, 1)[None]
        out = np.asarray(self.session.run(None, {self.input_name: np.ascontiguousarray(x)})[0], np.float32)
        if out.ndim < 2 or out.size != out.shape[-1] * out.shape[-2]:
            raise OnnxModelError(f"onnx depth: expected one [H, W] map per image, got {out.shape}")
        out = out.reshape(out.shape[-2:])
        s = view.size_px
        d = cv2.resize(out, (s, s), interpolation=cv2.INTER_LINEAR)
        if self.output == "disparity":
            d = self.disparity_scale / np.maximum(d, np.float32(1e-6))
        return d.astype(np.float32)
