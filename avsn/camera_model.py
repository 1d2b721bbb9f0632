"""The camera model shared by simulation and perception (paper 3.4; docs/architecture.md).

Pure numpy, no pybullet: perception builds its fisheye LUT bank from these very
numbers, and the simulator renders its fast-path windows with exactly the same
intrinsics, so a window rendered directly and a window rectified from the
fisheye show the same pixels.

Frames and conventions
- Body / camera frame (ROS REP-103): x forward (optical axis), y left, z up.
- Image pixels: u to the right, v down; pixel index i covers [i - 0.5, i + 0.5],
  so the principal point of an N-pixel axis is at (N - 1) / 2. This is the
  OpenGL rasterizer's convention (pixel centers sampled at i + 0.5 of the
  viewport), so the pybullet renders and the LUTs agree to sub-pixel accuracy.
- Fisheye: equidistant, r = f * theta, 640 x 640 px; theta_max = 80 deg at
  r = 320 px (160 deg across the image width). Outside the image circle nothing
  is seen (rgb black, range 0, person 0).
- Windows: five yaw offsets {-60, -30, 0, +30, +60} deg (index 0..4, 2 = center,
  positive yaw = to the left), each a 160 x 160 px pinhole with 40 deg
  horizontal and vertical field of view, f = 80 / tan(20 deg) = 219.80 px.
- Depth: pinhole windows carry z-depth (along the window's optical axis, m);
  the fisheye carries range along the ray (m).
"""

from __future__ import annotations

import math

import numpy as np

FISHEYE_SIZE_PX = 640
FISHEYE_THETA_MAX_RAD = math.radians(80.0)
FISHEYE_F_PX = (FISHEYE_SIZE_PX / 2) / FISHEYE_THETA_MAX_RAD  # 229.18 px/rad
FISHEYE_C_PX = (FISHEYE_SIZE_PX - 1) / 2

WINDOW_YAWS_DEG = (-60.0, -30.0, 0.0, 30.0, 60.0)
CENTER_WINDOW = 2
WINDOW_SIZE_PX = 160
WINDOW_FOV_DEG = 40.0
WINDOW_F_PX = (WINDOW_SIZE_PX / 2) / math.tan(math.radians(WINDOW_FOV_DEG / 2))  # 219.80 px
WINDOW_C_PX = (WINDOW_SIZE_PX - 1) / 2


def window_yaw_rad(index: int) -> float:
    """Yaw offset of window ``index`` (0..4), positive to the left."""
    if not 0 <= index < len(WINDOW_YAWS_DEG):
        raise ValueError(f"window index must be in 0..{len(WINDOW_YAWS_DEG) - 1}, got {index}")
    return math.radians(WINDOW_YAWS_DEG[index])


def yaw_rotation(yaw_rad: float) -> np.ndarray:
    """[3,3] rotation about +z (body frame), counter-clockwise seen from above."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def pinhole_rays(size_px: int, f_px: float, yaw_rad: float = 0.0) -> np.ndarray:
    """Unit rays [H,W,3] in the body frame for a square pinhole camera yawed by ``yaw_rad``.

    Returned rays are normalized; ``rays[..., 0]`` before rotation is cos of the
    angle to the optical axis.
    """
    c = (size_px - 1) / 2
    u, v = np.meshgrid(np.arange(size_px, dtype=np.float64), np.arange(size_px, dtype=np.float64))
    d = np.stack([np.ones_like(u), -(u - c) / f_px, -(v - c) / f_px], axis=-1)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    return d @ yaw_rotation(yaw_rad).T


def window_rays(index: int) -> np.ndarray:
    """Unit rays [160,160,3] (body frame) of window ``index``."""
    return pinhole_rays(WINDOW_SIZE_PX, WINDOW_F_PX, window_yaw_rad(index))


def fisheye_project(rays: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Equidistant projection of body-frame rays [...,3] to fisheye pixels (u, v) [...]."""
    rays = np.asarray(rays, dtype=np.float64)
    norm = np.linalg.norm(rays, axis=-1)
    theta = np.arccos(np.clip(rays[..., 0] / norm, -1.0, 1.0))
    right, down = -rays[..., 1], -rays[..., 2]
    lateral = np.hypot(right, down)
    safe = np.where(lateral > 1e-12, lateral, 1.0)
    r = FISHEYE_F_PX * theta
    u = FISHEYE_C_PX + r * np.where(lateral > 1e-12, right / safe, 0.0)
    v = FISHEYE_C_PX + r * np.where(lateral > 1e-12, down / safe, 0.0)
    return u, v


def fisheye_rays(size_px: int = FISHEYE_SIZE_PX) -> tuple[np.ndarray, np.ndarray]:
    """Unit rays [H,W,3] (body frame) of every fisheye pixel, and the in-circle mask [H,W]."""
    scale = FISHEYE_SIZE_PX / size_px
    idx = (np.arange(size_px, dtype=np.float64) + 0.5) * scale - 0.5
    u, v = np.meshgrid(idx, idx)
    du, dv = u - FISHEYE_C_PX, v - FISHEYE_C_PX
    r = np.hypot(du, dv)
    theta = r / FISHEYE_F_PX
    safe = np.where(r > 1e-12, r, 1.0)
    cu, cv = np.where(r > 1e-12, du / safe, 0.0), np.where(r > 1e-12, dv / safe, 0.0)
    st = np.sin(theta)
    rays = np.stack([np.cos(theta), -st * cu, -st * cv], axis=-1)
    return rays, theta <= FISHEYE_THETA_MAX_RAD


def window_lut(index: int) -> tuple[np.ndarray, np.ndarray]:
    """Float32 remap maps (map_x, map_y) [160,160]: window pixel -> fisheye pixel.

    Use with ``cv2.remap(fisheye, map_x, map_y, cv2.INTER_LINEAR)``.
    """
    u, v = fisheye_project(window_rays(index))
    return u.astype(np.float32), v.astype(np.float32)
