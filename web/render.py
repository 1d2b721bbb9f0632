"""The web view's pictures, drawn with cv2 from block snapshots (RGB arrays in, JPEG bytes out)."""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np

from avsn import camera_model as cm
from avsn.record.views import N_WINDOWS, lidar_points_world, window_outlines_px

SELECTED = (255, 200, 0)  # RGB
OTHER = (170, 170, 170)
MAP_PX = 360


def jpeg(img: np.ndarray, quality: int = 75) -> bytes:
    """JPEG of an RGB [H,W,3] or grey [H,W] picture (grey is encoded as one channel: cheaper)."""
    bgr = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("JPEG encoding failed")
    return buf.tobytes()


def fisheye_with_windows(rgb: np.ndarray, selected: int, size_px: int = 320) -> np.ndarray:
    """The fisheye frame scaled to ``size_px``, the five windows outlined, the selected one bold."""
    scale = size_px / rgb.shape[1]
    img = cv2.resize(rgb, (size_px, size_px), interpolation=cv2.INTER_LINEAR)
    for i, outline in enumerate(window_outlines_px()):
        if i == selected:
            continue
        pts = (outline * scale).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(img, [pts], True, OTHER, 1, cv2.LINE_AA)
    if 0 <= selected < N_WINDOWS:
        pts = (window_outlines_px()[selected] * scale).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(img, [pts], True, SELECTED, 3, cv2.LINE_AA)
    return img


@functools.lru_cache(maxsize=N_WINDOWS)
def _window_maps(index: int) -> tuple[np.ndarray, np.ndarray]:
    return cm.window_lut(index)


def selected_window(rgb: np.ndarray, selected: int) -> np.ndarray:
    """The rectified 160x160 view of the selected window (what fusion looks at)."""
    map_x, map_y = _window_maps(min(max(selected, 0), N_WINDOWS - 1))
    return cv2.remap(rgb, map_x, map_y, cv2.INTER_LINEAR)


def channel(img: np.ndarray, c: int, scale: int = 2) -> np.ndarray:
    """Channel ``c`` of the fused image as a grey picture, enlarged (nearest: keep the pixels)."""
    g = np.ascontiguousarray(img[..., c])
    return cv2.resize(g, (g.shape[1] * scale, g.shape[0] * scale), interpolation=cv2.INTER_NEAREST)


@functools.lru_cache(maxsize=1)
def _inferno() -> np.ndarray:
    """The 256-entry RGB table of cv2's inferno colour map [256,3]."""
    ramp = np.arange(256, dtype=np.uint8).reshape(256, 1)
    return cv2.cvtColor(cv2.applyColorMap(ramp, cv2.COLORMAP_INFERNO), cv2.COLOR_BGR2RGB).reshape(256, 3)


def heatmap(heat: np.ndarray, scale: int = 2) -> np.ndarray:
    """A [0,1] heatmap in the inferno colour map, enlarged (nearest)."""
    u8 = (np.clip(np.nan_to_num(heat), 0.0, 1.0) * 255).astype(np.uint8)
    u8 = cv2.resize(u8, (u8.shape[1] * scale, u8.shape[0] * scale), interpolation=cv2.INTER_NEAREST)
    return _inferno()[u8]


def top_down_map(
    pose: np.ndarray | None,
    goal_xy: np.ndarray | None,
    peds: np.ndarray,
    trails: list[np.ndarray],
    lidar_m: np.ndarray | None,
    span_m: float = 16.0,
) -> np.ndarray:
    """World x right, y up, centred on the rover: LiDAR returns, pedestrians with their paths, goal."""
    img = np.full((MAP_PX, MAP_PX, 3), 24, np.uint8)
    cx, cy = (float(pose[0]), float(pose[1])) if pose is not None else (0.0, 0.0)
    px_per_m = MAP_PX / span_m

    def to_px(xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, np.float64).reshape(-1, 2)
        u = (xy[:, 0] - cx) * px_per_m + MAP_PX / 2
        v = MAP_PX / 2 - (xy[:, 1] - cy) * px_per_m
        return np.stack([u, v], axis=1).astype(np.int32)

    for k in range(-int(span_m), int(span_m) + 1, 2):  # a 2 m grid, fixed to the world
        gx = int((math.floor(cx / 2) * 2 + k - cx) * px_per_m + MAP_PX / 2)
        gy = int(MAP_PX / 2 - (math.floor(cy / 2) * 2 + k - cy) * px_per_m)
        cv2.line(img, (gx, 0), (gx, MAP_PX), (40, 40, 40), 1)
        cv2.line(img, (0, gy), (MAP_PX, gy), (40, 40, 40), 1)
    if lidar_m is not None and pose is not None:  # 2x2 px dots, set directly (306 of them)
        uv = to_px(lidar_points_world(lidar_m, pose))
        uv = uv[(uv[:, 0] >= 0) & (uv[:, 0] < MAP_PX - 1) & (uv[:, 1] >= 0) & (uv[:, 1] < MAP_PX - 1)]
        for du in (0, 1):
            for dv in (0, 1):
                img[uv[:, 1] + dv, uv[:, 0] + du] = (120, 200, 255)
    for trail in trails:
        if len(trail) > 1:
            cv2.polylines(img, [to_px(trail).reshape(-1, 1, 2)], False, (150, 60, 60), 1, cv2.LINE_AA)
    for u, v in to_px(peds) if len(peds) else []:
        cv2.circle(img, (int(u), int(v)), max(3, int(0.3 * px_per_m)), (230, 60, 60), -1, cv2.LINE_AA)
    if goal_xy is not None:
        (u, v), r = to_px(goal_xy)[0], max(4, int(0.4 * px_per_m))
        u, v = int(np.clip(u, r, MAP_PX - r)), int(np.clip(v, r, MAP_PX - r))  # off the map: at its edge
        cv2.circle(img, (u, v), r, (60, 220, 90), 2, cv2.LINE_AA)
    if pose is not None:
        yaw = float(pose[5])
        c = np.array([MAP_PX / 2, MAP_PX / 2])
        fwd, left = np.array([math.cos(yaw), -math.sin(yaw)]), np.array([-math.sin(yaw), -math.cos(yaw)])
        s = max(6.0, 0.5 * px_per_m)
        tri = np.stack(
            [c + fwd * s * 1.4, c - fwd * s * 0.7 + left * s * 0.8, c - fwd * s * 0.7 - left * s * 0.8]
        )
        cv2.fillPoly(img, [tri.astype(np.int32).reshape(-1, 1, 2)], (80, 150, 255), cv2.LINE_AA)
    cv2.putText(img, f"{span_m:.0f} m", (6, MAP_PX - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (160, 160, 160), 1)
    return img
