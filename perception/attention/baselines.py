"""The two baselines the attention model must beat on held-out episodes (issue 7, item 4).

- ``current_position``: no prediction; the heatmap of the persons detected at time t (heat[t]).
- ``constant_velocity``: every track seen at time t moves on with the velocity of a least-squares
  line through its centroids in the T past frames of the sample (t-2.0 ... t s; a track seen only
  at t stands still), 2.0 s ahead; each becomes a Gaussian of its current box size in the
  dataset's target form, max over tracks (same construction as the targets).
"""

from __future__ import annotations

import numpy as np

from .dataset import AttentionDataset
from .targets import occupancy_heatmap


def current_position(ds: AttentionDataset, i: int) -> np.ndarray:
    """float32 [320,320]: the occupancy heatmap of frame t of sample ``i``."""
    t = int(ds.samples[i][-2])
    return np.asarray(ds.arrays["heat"][t], np.float32)


def extrapolate_tracks(ds: AttentionDataset, frames: np.ndarray) -> np.ndarray:
    """Boxes [K,4] (320 px) of the tracks seen at the current frame, moved to the target frame."""
    past, t = frames[:-1], int(frames[-2])
    horizon = int(frames[-1]) - t
    rows = {int(f): ds.frame_boxes(int(f)) for f in past}
    moved = []
    for row in rows[t]:
        track = row[1]
        times, centers = [], []
        for f in past:
            hit = rows[int(f)][rows[int(f)][:, 1] == track]
            if len(hit):
                x0, y0, x1, y1 = hit[0, 2:6]
                times.append(int(f) - t)
                centers.append(((x0 + x1) / 2, (y0 + y1) / 2))
        times_f = np.asarray(times, np.float64)
        centers_xy = np.asarray(centers, np.float64)
        if len(times_f) >= 2:
            # slope of the least-squares line through (time, centroid), per axis
            dt = times_f - times_f.mean()
            velocity = (dt[:, None] * (centers_xy - centers_xy.mean(0))).sum(0) / (dt**2).sum()
        else:
            velocity = np.zeros(2)
        shift = velocity * horizon
        x0, y0, x1, y1 = row[2:6].astype(np.float64)
        moved.append([x0 + shift[0], y0 + shift[1], x1 + shift[0], y1 + shift[1]])
    return np.asarray(moved, np.float64).reshape(-1, 4)


def constant_velocity(ds: AttentionDataset, i: int) -> np.ndarray:
    """float32 [320,320]: tracked persons extrapolated to the target frame (2.0 s ahead)."""
    frames = np.asarray(ds.samples[i], np.int64)
    boxes = extrapolate_tracks(ds, frames)
    return occupancy_heatmap(boxes, ds.target_form, ds.sigma_px)
