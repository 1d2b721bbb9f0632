"""The fused 96x96x3 observation image and the 192-D heat vector (paper 3.3.4, eq. 7, and 3.4).

How the paper's two channel descriptions are reconciled
-------------------------------------------------------
Section 3.3.4 lists the channels as (1) grayscale in [-1, 1] with the pedestrian boxes
overwritten by -1, (2) the attention model's predicted heatmap, (3) depth clipped to 0-10 m and
mapped to [-1, 1]. Section 3.4 describes the same image as the selected view's YOLO detections
rendered as thick box borders applied to the Sobel edge image, depth, and grayscale. The two
agree on grayscale and depth; they differ in the middle channel. We use one mapping:

- channel 0, ``gray``: luminance of the selected window in [-1, 1], pixels inside each person
  box set to -1 (3.3.4 channel 1, and 3.4's "grayscale");
- channel 1, ``edges``: Sobel edge magnitude of that luminance, scaled to [0, 1] and clipped,
  with every detection drawn on it as a box border of value 1, 2 px wide in the 96 px image
  (3.4 items 1 and 3, "YOLO mask applied to the Sobel edge image");
  when a heat source exists, the predicted heatmap (3.3.4 channel 2), reprojected from the
  center window into the selected window, is merged in by a pixel-wise maximum;
- channel 2, ``depth``: 0-10 m to [-1, 1] (both sections).

Why: 3.4 is the later and more specific description (it names what the selected view feeds and
adds the box borders and Sobel edges that 3.3.4 lacks), so its three streams are the channels.
The heatmap of 3.3.4 is produced on the center view (3.4: attention always runs on the center
window for temporal coherence), so it cannot be a channel of the selected view as it stands; the
paper's own answer is the 192-D heat vector of its column and row sums, which we always provide.
Where the center heatmap does see the selected view (the center window itself, or the 10 deg
overlap of the +-30 deg windows) we reproject it exactly (all windows share the camera center,
so the map is the rotation homography ``P R P^-1``) and merge it into channel 1 with a maximum:
predicted occupancy and current detections are both "person evidence" of value up to 1, the
maximum keeps each visible, and without a heat source (``heat="none"``, the YOLO+Depth
ablation) channel 1 is exactly the 3.4 edge-plus-borders image.

Resolution: gray and depth are made at the window's resolution and resized bilinearly to 96 x 96;
the edges are computed on the window's RGB after the same bilinear resize, and the borders drawn
there (so they survive by construction). Sobel magnitudes depend on the pixel size, and this keeps
channel 1 the same whatever size the window was rendered at: over the same 900 frames, its mean is
0.096 / 0.092 / 0.093 on the fast path at 96 px, the fisheye path and the fast path at 160 px
(computing it at 160 px before resizing gave 0.096 / 0.069 / 0.073, a training-to-runtime gap).

Normalization: each channel is standardized with the per-channel
mean and standard deviation of a generated training set (``fusion_stats.yaml`` next to this file,
made by ``python -m avsn.envs.fusion_stats``), and quantized to uint8 as
``clip(round(127.5 + z * 127.5 / Z_RANGE), 0, 255)`` with ``Z_RANGE = 4`` (+-4 sigma spans the
byte). :func:`dequantize` inverts the last step for an encoder that wants the z-scores.
"""

from __future__ import annotations

import dataclasses
import math
from importlib import resources
from pathlib import Path

import cv2
import numpy as np

from avsn import camera_model as cm
from avsn.config import load_yaml
from avsn.limits import FUSED_SIZE_PX, HEAT_VECTOR_DIM

from .depth import depth_to_unit
from .edges import sobel_magnitude
from .lut_bank import BODY_TO_CV
from .view import Detections, WindowView

CHANNELS = ("gray", "edges", "depth")
Z_RANGE = 4.0
BOX_VALUE = -1.0  # channel 0 inside person boxes
BORDER_VALUE = 1.0  # channel 1 on detection borders


class FusionError(ValueError):
    """Inputs of the fusion that do not fit (shapes, ranges, statistics)."""


@dataclasses.dataclass(frozen=True)
class FusionStats:
    """Per-channel statistics of the raw (resized, not yet normalized) channels over a training set."""

    mean: tuple[float, float, float]
    std: tuple[float, float, float]
    frames: int = 0
    command: str = ""  # the command that made them
    made_utc: str = ""
    notes: str = ""

    def __post_init__(self):
        if any(not s > 0 or not math.isfinite(s) for s in self.std):
            raise FusionError(f"fusion stats: every std must be finite and > 0, got {list(self.std)}")


@dataclasses.dataclass(frozen=True)
class FusionConfig:
    size_px: int = FUSED_SIZE_PX
    border_px: int = 2  # detection border width in fused (96 px) pixels
    edge_full_scale: float = 1.0  # Sobel magnitude (unit step = 4) that maps to edge value 1
    stats: str | None = None  # statistics YAML; None: the packaged fusion_stats.yaml

    def __post_init__(self):
        if self.size_px != FUSED_SIZE_PX:
            raise FusionError(f"fusion.size_px: the observation is {FUSED_SIZE_PX} px, got {self.size_px}")
        if self.border_px < 1 or self.edge_full_scale <= 0:
            raise FusionError("fusion: border_px must be >= 1 and edge_full_scale > 0")


def packaged_stats_path() -> Path:
    return Path(str(resources.files("avsn.perception") / "fusion_stats.yaml"))


def load_stats(path: str | Path | None = None) -> FusionStats:
    return load_yaml(FusionStats, packaged_stats_path() if path is None else path)


# ---------------------------------------------------------------------- raw channels
def box_pixels(box: np.ndarray, size: int) -> tuple[int, int, int, int]:
    """Integer pixel range [x0, x1) x [y0, y1) of every pixel a box (pixel-edge coords) touches."""
    x0, y0, x1, y1 = (float(v) for v in box)
    xa, ya = max(0, math.floor(x0)), max(0, math.floor(y0))
    xb, yb = min(size, math.ceil(x1)), min(size, math.ceil(y1))
    return xa, ya, xb, yb


def gray_channel(rgb: np.ndarray, detections: Detections) -> np.ndarray:
    """Luminance (ITU-R 601, cv2) in [-1, 1], person boxes overwritten by -1. float32 [S,S]."""
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32) * np.float32(2.0 / 255.0) - np.float32(1)
    size = gray.shape[0]
    for box in detections.boxes:
        xa, ya, xb, yb = box_pixels(box, size)
        gray[ya:yb, xa:xb] = BOX_VALUE
    return gray


def edge_channel(rgb: np.ndarray, detections: Detections, border_px: int, full_scale: float) -> np.ndarray:
    """Sobel magnitude of the luminance scaled to [0, 1], detection borders drawn as 1. float32 [S,S]."""
    gray01 = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32) * np.float32(1.0 / 255.0)
    edges = np.minimum(sobel_magnitude(gray01) * np.float32(1.0 / full_scale), np.float32(1.0))
    size = edges.shape[0]
    t = int(border_px)
    for box in detections.boxes:
        xa, ya, xb, yb = box_pixels(box, size)
        if xb <= xa or yb <= ya:
            continue
        # the border lies inside the box, so it never marks pixels outside the detection
        edges[ya : min(yb, ya + t), xa:xb] = BORDER_VALUE
        edges[max(ya, yb - t) : yb, xa:xb] = BORDER_VALUE
        edges[ya:yb, xa : min(xb, xa + t)] = BORDER_VALUE
        edges[ya:yb, max(xa, xb - t) : xb] = BORDER_VALUE
    return edges


# ---------------------------------------------------------------------- heat
def heat_vector(heatmap: np.ndarray | None) -> np.ndarray:
    """The 192-D density of the center-view heatmap [96,96]: 96 column sums, then 96 row sums."""
    if heatmap is None:
        return np.zeros(HEAT_VECTOR_DIM, np.float32)
    h = np.asarray(heatmap, np.float32)
    if h.shape != (FUSED_SIZE_PX, FUSED_SIZE_PX):
        raise FusionError(f"heatmap must be [{FUSED_SIZE_PX},{FUSED_SIZE_PX}], got {h.shape}")
    return np.concatenate([h.sum(axis=0), h.sum(axis=1)]).astype(np.float32)


def window_homography(src_window: int, dst_window: int, size_px: int = FUSED_SIZE_PX) -> np.ndarray:
    """[3,3] map from dst-window pixels to src-window pixels (same camera center, pure rotation)."""
    f = (size_px / 2) / math.tan(math.radians(cm.WINDOW_FOV_DEG / 2))
    c = (size_px - 1) / 2
    P = np.array([[f, 0.0, c], [0.0, f, c], [0.0, 0.0, 1.0]])
    r_src = BODY_TO_CV @ cm.yaw_rotation(cm.window_yaw_rad(src_window)) @ BODY_TO_CV.T
    r_dst = BODY_TO_CV @ cm.yaw_rotation(cm.window_yaw_rad(dst_window)) @ BODY_TO_CV.T
    return P @ r_src.T @ r_dst @ np.linalg.inv(P)


_HOMOGRAPHIES = {k: window_homography(cm.CENTER_WINDOW, k) for k in range(len(cm.WINDOW_YAWS_DEG))}


def heat_in_window(heatmap: np.ndarray, window: int) -> np.ndarray:
    """The center-view heatmap [96,96] as seen from window ``window`` (0 where the center sees nothing)."""
    h = np.asarray(heatmap, np.float32)
    if window == cm.CENTER_WINDOW:
        return h
    return cv2.warpPerspective(
        h,
        _HOMOGRAPHIES[window],
        (FUSED_SIZE_PX, FUSED_SIZE_PX),
        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0.0,
    )


# ---------------------------------------------------------------------- fusion
def quantize(z: np.ndarray) -> np.ndarray:
    q = np.rint(z * np.float32(127.5 / Z_RANGE) + np.float32(127.5))
    return np.clip(q, 0, 255).astype(np.uint8)


def dequantize(q: np.ndarray) -> np.ndarray:
    """uint8 fused image -> the z-scores it was quantized from (float32, to within 1/32 sigma)."""
    return (q.astype(np.float32) - np.float32(127.5)) * np.float32(Z_RANGE / 127.5)


class Fuser:
    """Raw channels -> bilinear resize -> standardize -> uint8, with the configured statistics."""

    def __init__(self, config: FusionConfig | None = None, stats: FusionStats | None = None):
        self.config = config or FusionConfig()
        self.stats = stats or load_stats(self.config.stats)
        self.mean = np.asarray(self.stats.mean, np.float32)
        self.inv_std = (1.0 / np.asarray(self.stats.std, np.float64)).astype(np.float32)

    def raw_channels(
        self,
        view: WindowView,
        detections: Detections,
        depth_m: np.ndarray | None,
        window: int,
        heatmap: np.ndarray | None = None,
    ) -> np.ndarray:
        """float32 [96,96,3] before standardization: gray [-1,1], edges [0,1], depth [-1,1]."""
        s, n = view.size_px, self.config.size_px
        stack = np.empty((s, s, 3), np.float32)
        stack[..., 0] = gray_channel(view.rgb, detections)
        stack[..., 2] = depth_to_unit(depth_m, (s, s))
        stack[..., 1] = 0.0
        out = stack if s == n else cv2.resize(stack, (n, n), interpolation=cv2.INTER_LINEAR)
        # edges at the fused resolution: the same statistics whatever the window's render size
        rgb = view.rgb if s == n else cv2.resize(view.rgb, (n, n), interpolation=cv2.INTER_LINEAR)
        out[..., 1] = edge_channel(rgb, detections.scaled(n / s), round(self.config.border_px),
                                   self.config.edge_full_scale)  # fmt: skip
        if heatmap is not None:
            np.maximum(out[..., 1], heat_in_window(heatmap, window), out=out[..., 1])
        return out

    def normalize(self, raw: np.ndarray) -> np.ndarray:
        """float32 [96,96,3] raw channels -> uint8 [96,96,3]."""
        return quantize((raw - self.mean) * self.inv_std)

    def fuse(self, view, detections, depth_m, window, heatmap=None) -> np.ndarray:
        return self.normalize(self.raw_channels(view, detections, depth_m, window, heatmap))
