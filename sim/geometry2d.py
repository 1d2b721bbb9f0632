"""Planar geometry of footprints: circles and oriented rectangles (numpy, vectorized).

Every obstacle stands on the ground as a vertical prism, so its collision with
the rover and with pedestrians is decided in the ground plane. Rectangles are
rows ``(x, y, half_x, half_y, yaw)``, circles rows ``(x, y, radius)``.
"""

from __future__ import annotations

import numpy as np


def _rotate(vec: np.ndarray, cos: np.ndarray, sin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return vec[..., 0] * cos - vec[..., 1] * sin, vec[..., 0] * sin + vec[..., 1] * cos


def point_distances(points: np.ndarray, circles: np.ndarray, rects: np.ndarray):
    """Signed distances and outward unit normals from points [N,2] to every footprint.

    Returns (dist [N,M], normal [N,M,2]) with M = len(circles) + len(rects);
    a negative distance means the point is inside.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    out_d, out_n = [], []
    if len(circles):
        delta = points[:, None, :] - circles[None, :, :2]
        norm = np.linalg.norm(delta, axis=-1)
        safe = np.where(norm > 1e-9, norm, 1.0)
        normal = np.where((norm > 1e-9)[..., None], delta / safe[..., None], np.array([1.0, 0.0]))
        out_d.append(norm - circles[None, :, 2])
        out_n.append(normal)
    if len(rects):
        cos, sin = np.cos(rects[:, 4]), np.sin(rects[:, 4])
        delta = points[:, None, :] - rects[None, :, :2]
        lx, ly = _rotate(delta, cos, -sin)  # into the rectangle's frame
        hx, hy = rects[None, :, 2], rects[None, :, 3]
        qx, qy = np.abs(lx) - hx, np.abs(ly) - hy
        outside = np.hypot(np.maximum(qx, 0), np.maximum(qy, 0))
        inside = np.minimum(np.maximum(qx, qy), 0.0)
        dist = outside + inside
        cx, cy = np.clip(lx, -hx, hx), np.clip(ly, -hy, hy)
        nx, ny = lx - cx, ly - cy
        nn = np.hypot(nx, ny)
        # inside: push out through the nearest side
        x_side = qx > qy
        nx = np.where(
            nn > 1e-9, nx / np.where(nn > 1e-9, nn, 1), np.where(x_side, np.sign(lx) + (lx == 0), 0)
        )
        ny = np.where(
            nn > 1e-9, ny / np.where(nn > 1e-9, nn, 1), np.where(x_side, 0, np.sign(ly) + (ly == 0))
        )
        wx, wy = nx * cos - ny * sin, nx * sin + ny * cos
        out_d.append(dist)
        out_n.append(np.stack([wx, wy], axis=-1))
    if not out_d:
        return np.zeros((len(points), 0)), np.zeros((len(points), 0, 2))
    return np.concatenate(out_d, axis=1), np.concatenate(out_n, axis=1)


def rect_circle_distance(rect: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """Surface-to-surface distance [M] from one rectangle (5,) to circles [M,3] (negative = overlap)."""
    d, _ = point_distances(circles[:, :2], np.zeros((0, 3)), np.asarray(rect, dtype=np.float64)[None])
    return d[:, 0] - circles[:, 2]


def bounding_radii(circles: np.ndarray, rects: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Radius of the disc around each footprint's center that contains it (for cheap pre-filtering)."""
    return circles[:, 2].copy(), np.hypot(rects[:, 2], rects[:, 3])


def near(xy: np.ndarray, reach: float, circles, rects, radii) -> tuple[np.ndarray, np.ndarray]:
    """The footprints that come within ``reach`` of any point in ``xy`` [N,2] (bounding-disc test)."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    rc, rr = radii
    keep_c = (np.linalg.norm(circles[None, :, :2] - xy[:, None], axis=-1) < (rc + reach)[None]).any(0)
    keep_r = (np.linalg.norm(rects[None, :, :2] - xy[:, None], axis=-1) < (rr + reach)[None]).any(0)
    return circles[keep_c], rects[keep_r]


def _corners(rects: np.ndarray) -> np.ndarray:
    """[M,4,2] corners of rectangles."""
    signs = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=np.float64)
    local = signs[None] * rects[:, None, 2:4]
    cos, sin = np.cos(rects[:, 4])[:, None], np.sin(rects[:, 4])[:, None]
    x, y = _rotate(local, cos, sin)
    return np.stack([x, y], axis=-1) + rects[:, None, :2]


def rect_overlaps(rect: np.ndarray, rects: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Separating-axis test of one rectangle (5,) against rects [M,5]; True where they overlap.

    ``margin`` grows the single rectangle on every side.
    """
    if len(rects) == 0:
        return np.zeros(0, dtype=bool)
    a = np.asarray(rect, dtype=np.float64).copy()
    a[2:4] += margin
    ca = _corners(a[None])[0]  # [4,2]
    cb = _corners(rects)  # [M,4,2]
    axes_a = np.array([[np.cos(a[4]), np.sin(a[4])], [-np.sin(a[4]), np.cos(a[4])]])  # [2,2]
    axes_b = np.stack(
        [
            np.stack([np.cos(rects[:, 4]), np.sin(rects[:, 4])], -1),
            np.stack([-np.sin(rects[:, 4]), np.cos(rects[:, 4])], -1),
        ],
        axis=1,
    )  # [M,2,2]
    axes = np.concatenate([np.broadcast_to(axes_a, (len(rects), 2, 2)), axes_b], axis=1)  # [M,4,2]
    pa = np.einsum("kd,mad->mak", ca, axes)  # [M,4axes,4corners]
    pb = np.einsum("mkd,mad->mak", cb, axes)
    separated = (pa.max(-1) < pb.min(-1)) | (pb.max(-1) < pa.min(-1))
    return ~separated.any(axis=1)


def rect_hits(rect: np.ndarray, circles: np.ndarray, rects: np.ndarray, margin: float = 0.0) -> bool:
    """Whether rectangle ``rect`` (grown by ``margin``) overlaps any circle or rectangle."""
    if len(circles) and (rect_circle_distance(rect, circles) < margin).any():
        return True
    return bool(len(rects) and rect_overlaps(rect, rects, margin).any())


def segment_clear(p0, p1, circles, rects, clearance: float, step_m: float = 0.1) -> bool:
    """Whether every point of the segment p0-p1 keeps ``clearance`` from all footprints."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    n = max(2, int(np.ceil(np.linalg.norm(p1 - p0) / step_m)) + 1)
    pts = p0[None] + np.linspace(0, 1, n)[:, None] * (p1 - p0)[None]
    d, _ = point_distances(pts, circles, rects)
    return bool(d.size == 0 or d.min() >= clearance)
