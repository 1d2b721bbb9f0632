"""Geometry both viewers draw: the five window outlines on the fisheye, LiDAR points in the world."""

from __future__ import annotations

import functools
import math

import numpy as np

from avsn import camera_model as cm

N_WINDOWS = len(cm.WINDOW_YAWS_DEG)


@functools.lru_cache(maxsize=1)
def window_outlines_px() -> tuple[np.ndarray, ...]:
    """Per window, the border of its rectified view projected onto the fisheye, (u, v) px [K,2]."""
    out = []
    for i in range(N_WINDOWS):
        map_u, map_v = cm.window_lut(i)  # [160,160]: window pixel -> fisheye pixel
        border_u = np.concatenate([map_u[0, :], map_u[:, -1], map_u[-1, ::-1], map_u[::-1, 0]])
        border_v = np.concatenate([map_v[0, :], map_v[:, -1], map_v[-1, ::-1], map_v[::-1, 0]])
        pts = np.stack([border_u, border_v], axis=1)[::8]  # every 8th border pixel is smooth enough
        out.append(pts.astype(np.float32))
    return tuple(out)


def lidar_points_world(ranges_m: np.ndarray, pose: np.ndarray, max_range_m: float = 30.0) -> np.ndarray:
    """LiDAR returns [K,2] in the world frame (beam k at azimuth -pi + k*2pi/N around the rover yaw)."""
    ranges_m = np.asarray(ranges_m, np.float64)
    n = ranges_m.size
    az = -math.pi + np.arange(n) * (2 * math.pi / n) + float(pose[5])
    ok = np.isfinite(ranges_m) & (ranges_m > 0) & (ranges_m < max_range_m)
    r = ranges_m[ok]
    return np.stack([pose[0] + r * np.cos(az[ok]), pose[1] + r * np.sin(az[ok])], axis=1)


def lidar_angles(n: int) -> tuple[float, float]:
    """(start, end) azimuth of an N-beam scan, radians."""
    return -math.pi, -math.pi + (n - 1) * (2 * math.pi / n)
