"""The per-frame perception: selected window -> detections, depth, fused image; and the
observation dictionary (paper 3.4). The gymnasium environment and the ``fusion`` role call exactly
these functions, so both give the same bytes for the same frame.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .depth import DepthSource, make_depth
from .detectors import Detector, make_detector
from .fusion import Fuser, FusionConfig, heat_vector
from .lut_bank import LutBank
from .view import Detections, WindowView

OBSERVATION_KEYS = ("fused_image", "heat_vector", "vis_window", "imu", "target", "velocities")


@dataclasses.dataclass
class Percept:
    fused_image: np.ndarray  # uint8 [96,96,3]
    heat_vector: np.ndarray  # float32 [192]
    detections: Detections  # in window pixels
    raw: np.ndarray  # float32 [96,96,3]: the channels before standardization (statistics, debugging)


class Perception:
    """Detector + depth source + fuser, configured once."""

    def __init__(
        self,
        detector: str | Detector = "sim",
        depth: str | DepthSource = "sim",
        fusion: FusionConfig | None = None,
        detector_params: dict[str, Any] | None = None,
        depth_params: dict[str, Any] | None = None,
    ):
        self.detector = (
            detector if isinstance(detector, Detector) else make_detector(detector, **(detector_params or {}))
        )
        self.depth = depth if isinstance(depth, DepthSource) else make_depth(depth, **(depth_params or {}))
        self.fuser = Fuser(fusion)
        self.last_raw: np.ndarray | None = None

    def reset(self, seed: int | None = None) -> None:
        self.detector.reset(seed)

    def perceive(self, view: WindowView, window: int, heatmap: np.ndarray | None = None) -> Percept:
        """One frame: ``view`` is the selected window ``window``; ``heatmap`` the center-view [96,96]."""
        dets = self.detector.detect(view)
        raw = self.fuser.raw_channels(view, dets, self.depth.depth_m(view), window, heatmap)
        self.last_raw = raw
        return Percept(self.fuser.normalize(raw), heat_vector(heatmap), dets, raw)


def rectified_view(
    bank: LutBank,
    rgb: np.ndarray,
    range_m: np.ndarray | None,
    person_id: np.ndarray | None,
    window: int,
) -> WindowView:
    """Window ``window`` of a fisheye frame (rgb bilinear; depth as z-depth and ids nearest)."""
    return WindowView(
        bank.rectify_rgb(rgb, window),
        None if range_m is None else bank.rectify_depth(range_m, window),
        None if person_id is None else bank.rectify_nearest(person_id, window),
    )


def observation(
    fused_image: np.ndarray,
    heat_vec: np.ndarray,
    vis_window: int,
    imu: np.ndarray,
    target: np.ndarray,
    velocities: np.ndarray,
) -> dict[str, Any]:
    """The observation dictionary with the paper's keys and dtypes (vis_window a numpy int64)."""
    return {
        "fused_image": np.asarray(fused_image, np.uint8),
        "heat_vector": np.asarray(heat_vec, np.float32),
        "vis_window": np.int64(vis_window),
        "imu": np.asarray(imu, np.float32).reshape(3),
        "target": np.asarray(target, np.float32).reshape(2),
        "velocities": np.asarray(velocities, np.float32).reshape(2),
    }
