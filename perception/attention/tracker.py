"""The distance-based tracker that links detections over time into short trajectories (paper 3.1).

Each frame, every live track predicts its centroid one frame ahead (last position plus its last
per-frame displacement, so two people crossing keep their ids), and detections are assigned to
tracks by minimum total centroid distance (Hungarian, scipy.optimize.linear_sum_assignment). A pair
farther apart than the gate is never linked; the gate grows with the box size because a near
person moves more pixels per frame than a distant one. Unmatched detections start new tracks;
a track not seen for more than ``max_missed`` frames dies. Track ids count up from ``first_id``,
so one tracker (or one ``first_id`` per episode) gives ids unique over a whole dataset.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import linear_sum_assignment


@dataclasses.dataclass
class Track:
    track_id: int
    center_xy: np.ndarray  # float64 [2], last matched centroid
    velocity_xy: np.ndarray  # float64 [2], px per frame
    size_wh: np.ndarray  # float64 [2], last matched box size
    missed: int = 0  # frames since the last match
    hits: int = 1

    def predicted(self) -> np.ndarray:
        return self.center_xy + self.velocity_xy * (self.missed + 1)


def box_centers(boxes: np.ndarray) -> np.ndarray:
    boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
    return np.stack([(boxes[:, 0] + boxes[:, 2]) / 2, (boxes[:, 1] + boxes[:, 3]) / 2], axis=1)


class CentroidTracker:
    """``update(boxes [N,4]) -> ids int64 [N]``, one call per frame, in frame order.

    gate_px + gate_size_frac * max(box width, height) is the largest centroid distance (px,
    between a track's prediction and a detection) that may be linked.
    """

    def __init__(
        self, gate_px: float = 40.0, gate_size_frac: float = 0.5, max_missed: int = 3, first_id: int = 0
    ):
        if gate_px <= 0 or gate_size_frac < 0 or max_missed < 0:
            raise ValueError("CentroidTracker: need gate_px > 0, gate_size_frac >= 0, max_missed >= 0")
        self.gate_px = float(gate_px)
        self.gate_size_frac = float(gate_size_frac)
        self.max_missed = int(max_missed)
        self.next_id = int(first_id)
        self.tracks: list[Track] = []

    def reset(self, first_id: int | None = None) -> None:
        """Forget every track (a new episode); ids go on counting unless ``first_id`` is given."""
        self.tracks = []
        if first_id is not None:
            self.next_id = int(first_id)

    def update(self, boxes: np.ndarray) -> np.ndarray:
        boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
        centers = box_centers(boxes)
        sizes = np.abs(boxes[:, 2:] - boxes[:, :2])
        ids = np.full(len(boxes), -1, np.int64)
        if self.tracks and len(boxes):
            pred = np.array([t.predicted() for t in self.tracks])  # [K,2]
            dist = np.linalg.norm(pred[:, None, :] - centers[None, :, :], axis=-1)  # [K,N]
            track_size = np.array([t.size_wh.max() for t in self.tracks])
            gate = self.gate_px + self.gate_size_frac * np.maximum(track_size[:, None], sizes.max(1)[None])
            # pairs beyond the gate get a cost no in-gate assignment can reach, then are dropped
            cost = np.where(dist <= gate, dist, 1e6 + dist)
            rows, cols = linear_sum_assignment(cost)
            for k, n in zip(rows, cols, strict=True):
                if dist[k, n] > gate[k, n]:
                    continue
                t = self.tracks[k]
                t.velocity_xy = (centers[n] - t.center_xy) / (t.missed + 1)
                t.center_xy, t.size_wh = centers[n], sizes[n]
                t.missed, t.hits = 0, t.hits + 1
                ids[n] = t.track_id
        matched = set(ids[ids >= 0].tolist())
        for t in self.tracks:
            if t.track_id not in matched:
                t.missed += 1
        self.tracks = [t for t in self.tracks if t.missed <= self.max_missed]
        for n in np.flatnonzero(ids < 0):
            t = Track(self.next_id, centers[n], np.zeros(2), sizes[n])
            self.tracks.append(t)
            ids[n] = t.track_id
            self.next_id += 1
        return ids
