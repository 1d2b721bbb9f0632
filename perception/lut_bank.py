"""The fisheye model and the remap LUT bank: five rectified windows from one fisheye frame (paper 3.4).

The camera is the equidistant fisheye of :mod:`avsn.camera_model` (r = f * theta, 640 px,
160 deg across). Each of the five windows (yaw -60, -30, 0, +30, +60 deg, positive to the left) is
a 160 px pinhole with a 40 deg field of view. Its look-up table comes from
``cv2.fisheye.initUndistortRectifyMap`` (OpenCV's Kannala-Brandt model with all distortion
coefficients zero is exactly the equidistant model) with a rotation that turns the window's
optical axis to its yaw, and is stored as OpenCV's fixed-point maps (``cv2.convertMaps`` to
``CV_16SC2``: integer pixel plus a 1/32 px interpolation index), which remap about twice as fast
as float maps.

Building the bank takes a few tens of milliseconds; it is built once per camera and cached on
disk under a key that hashes every camera parameter (and OpenCV's version), so a changed camera
never reuses a stale table. The cache dir is ``$AVSN_CACHE_DIR/lut`` or ``~/.cache/avsn/lut``
unless given.

Frames: body x forward, y left, z up (REP-103); OpenCV's camera frame is x right, y down,
z forward, so ``C = [[0,-1,0],[0,0,-1],[1,0,0]]`` maps body to OpenCV.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
from pathlib import Path

import cv2
import numpy as np

from avsn import camera_model as cm

log = logging.getLogger(__name__)

LUT_FORMAT_VERSION = 1
BODY_TO_CV = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
INTER_TAB_SIZE = 32  # cv2's fixed-point maps: fractional part in 1/32 px steps


class LutCacheError(RuntimeError):
    """A cached LUT file is unreadable or does not match the camera it is filed under."""


@dataclasses.dataclass(frozen=True)
class FisheyeCamera:
    """Intrinsics of the equidistant fisheye and of the rectified windows (defaults: camera_model)."""

    size_px: int = cm.FISHEYE_SIZE_PX
    f_px: float = cm.FISHEYE_F_PX
    c_px: float = cm.FISHEYE_C_PX
    distortion: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # Kannala-Brandt k1..k4
    window_yaws_deg: tuple[float, ...] = cm.WINDOW_YAWS_DEG
    window_size_px: int = cm.WINDOW_SIZE_PX
    window_f_px: float = cm.WINDOW_F_PX
    window_c_px: float = cm.WINDOW_C_PX

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.f_px, 0.0, self.c_px], [0.0, self.f_px, self.c_px], [0.0, 0.0, 1.0]])

    @property
    def D(self) -> np.ndarray:
        return np.array(self.distortion, dtype=np.float64).reshape(4, 1)

    @property
    def P(self) -> np.ndarray:
        f, c = self.window_f_px, self.window_c_px
        return np.array([[f, 0.0, c], [0.0, f, c], [0.0, 0.0, 1.0]])

    def window_rotation(self, index: int) -> np.ndarray:
        """R of initUndistortRectifyMap for window ``index``: fisheye camera frame -> window frame.

        OpenCV maps a window pixel to the fisheye ray ``R^-1 P^-1 [u, v, 1]``; a window yawed by
        psi has its rays ``C Rz(psi) C^T`` times the unyawed ones, so ``R = C Rz(psi)^T C^T``.
        """
        yaw = np.radians(self.window_yaws_deg[index])
        return BODY_TO_CV @ cm.yaw_rotation(yaw).T @ BODY_TO_CV.T

    def cache_key(self) -> str:
        data = dataclasses.asdict(self)
        data.update(format=LUT_FORMAT_VERSION, opencv=cv2.__version__)
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


@dataclasses.dataclass
class Lut:
    """One window's fixed-point maps: ``map1`` int16 [S,S,2] (x, y), ``map2`` uint16 [S,S] (1/32 px)
    for bilinear sampling, and ``map_nn`` int16 [S,S,2] (rounded) for nearest-neighbour sampling."""

    map1: np.ndarray
    map2: np.ndarray
    map_nn: np.ndarray

    def float_maps(self) -> tuple[np.ndarray, np.ndarray]:
        """The sub-pixel source positions (map_x, map_y) float32 [S,S] these maps sample."""
        frac_x = (self.map2 & (INTER_TAB_SIZE - 1)).astype(np.float32) / INTER_TAB_SIZE
        frac_y = (self.map2 >> 5).astype(np.float32) / INTER_TAB_SIZE
        return self.map1[..., 0] + frac_x, self.map1[..., 1] + frac_y


def default_cache_dir() -> Path:
    root = os.environ.get("AVSN_CACHE_DIR")
    return (Path(root) if root else Path.home() / ".cache" / "avsn") / "lut"


def build_lut(camera: FisheyeCamera, index: int) -> Lut:
    """Window ``index``'s LUT from ``cv2.fisheye.initUndistortRectifyMap``, fixed point."""
    size = (camera.window_size_px, camera.window_size_px)
    map_x, map_y = cv2.fisheye.initUndistortRectifyMap(
        camera.K, camera.D, camera.window_rotation(index), camera.P, size, cv2.CV_32FC1
    )
    map1, map2 = cv2.convertMaps(map_x, map_y, cv2.CV_16SC2)
    map_nn, _ = cv2.convertMaps(map_x, map_y, cv2.CV_16SC2, nninterpolation=True)
    return Lut(map1, map2, map_nn)


class LutBank:
    """One LUT per window, from the disk cache or built (and then cached)."""

    def __init__(self, camera: FisheyeCamera | None = None, cache_dir: str | Path | None = None):
        self.camera = camera or FisheyeCamera()
        self.cache_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
        self.path = self.cache_dir / f"fisheye_windows_{self.camera.cache_key()}.npz"
        self.luts = self._load() or self._build()
        s = self.camera.window_size_px
        # fisheye range -> window z-depth: cos of each window pixel's angle to the optical axis
        self.range_to_z = cm.pinhole_rays(s, self.camera.window_f_px)[..., 0].astype(np.float32)

    def __len__(self) -> int:
        return len(self.luts)

    def _load(self) -> list[Lut] | None:
        if not self.path.is_file():
            return None
        try:
            with np.load(self.path) as z:
                if str(z["key"]) != self.camera.cache_key():
                    raise LutCacheError(f"{self.path}: filed under another camera (key {z['key']})")
                luts = [
                    Lut(z[f"map1_{k}"], z[f"map2_{k}"], z[f"mapnn_{k}"])
                    for k in range(len(self.camera.window_yaws_deg))
                ]
        except (OSError, KeyError, ValueError, LutCacheError) as e:
            log.warning("LUT cache %s unusable (%s); rebuilding", self.path, e)
            return None
        s = self.camera.window_size_px
        if any(lut.map1.shape != (s, s, 2) or lut.map_nn.dtype != np.int16 for lut in luts):
            log.warning("LUT cache %s has wrong shapes; rebuilding", self.path)
            return None
        return luts

    def _build(self) -> list[Lut]:
        luts = [build_lut(self.camera, k) for k in range(len(self.camera.window_yaws_deg))]
        arrays = {"key": np.array(self.camera.cache_key())}
        for k, lut in enumerate(luts):
            arrays[f"map1_{k}"], arrays[f"map2_{k}"], arrays[f"mapnn_{k}"] = lut.map1, lut.map2, lut.map_nn
        try:
            self.cache_dir.mkdir(parents=True, exist_ok=True)
            tmp = self.path.with_name(f"{self.path.stem}.{os.getpid()}.tmp.npz")
            np.savez(tmp, **arrays)
            os.replace(tmp, self.path)  # concurrent builders: the last complete file wins
        except OSError as e:
            log.warning("cannot write the LUT cache %s (%s); the bank stays in memory", self.path, e)
        return luts

    def _lut(self, index: int) -> Lut:
        if not 0 <= index < len(self.luts):
            raise ValueError(f"window index must be in 0..{len(self.luts) - 1}, got {index}")
        return self.luts[index]

    def rectify_rgb(self, rgb: np.ndarray, index: int) -> np.ndarray:
        """Bilinear, fixed point; outside the image circle black."""
        lut = self._lut(index)
        return cv2.remap(rgb, lut.map1, lut.map2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)

    def rectify_nearest(self, image: np.ndarray, index: int) -> np.ndarray:
        """Nearest neighbour (labels, depth: never blend across a boundary)."""
        lut = self._lut(index)
        return cv2.remap(image, lut.map_nn, None, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT)

    def rectify_depth(self, range_m: np.ndarray, index: int) -> np.ndarray:
        """Fisheye range along the ray [H,W] -> the window's z-depth [S,S] (what the fast path renders)."""
        return self.rectify_nearest(range_m, index) * self.range_to_z
