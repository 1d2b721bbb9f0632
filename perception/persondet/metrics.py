"""Precision and recall at IoU 0.5 for persons within 8 m, with ignore regions.

Ground truth of a window (the dataset's box rows, see data.py) splits into
- **care** boxes: persons at most ``max_dist_m`` (8 m, horizontal camera-to-person distance)
  away, with at least ``min_pixels`` (12, the ``sim`` detector's rule) visible pixels and a box
  at least ``min_height_px`` (16) tall and ``min_width_px`` (6) wide in 160 px window units
  (scaled for other window sizes): these must be found;
- **ignore** boxes: every other visible person (farther than 8 m, or only a sliver: cut by the
  window edge or hidden behind an obstacle).

Detections are matched greedily in descending score order: to the unmatched care box of highest
IoU if that IoU is at least 0.5 (true positive); otherwise a detection that overlaps an ignore
box (IoU >= 0.5, or at least half of the detection inside it) counts as neither a hit nor a false
positive; any other detection is a false positive (a second box on an already matched person
included). Unmatched care boxes are misses. Ignore boxes are never misses.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
from tqdm import tqdm

from ..detectors import Detector
from ..view import WindowView
from .boxes import ioa_matrix, iou_matrix

IOU_THRESHOLD = 0.5
REFERENCE_PX = 160


@dataclasses.dataclass(frozen=True)
class GroundTruthRule:
    max_dist_m: float = 8.0
    min_pixels: int = 12
    min_height_px: float = 16.0  # in 160 px window units
    min_width_px: float = 6.0


@dataclasses.dataclass
class GroundTruth:
    care: np.ndarray  # float32 [N,4]
    ignore: np.ndarray  # float32 [M,4]
    care_dist_m: np.ndarray | None = None  # float32 [N], for recall by distance


def ground_truth(rows: np.ndarray, size_px: int, rule: GroundTruthRule | None = None) -> GroundTruth:
    """Split one window's box rows (image, x0, y0, x1, y1, dist_m, pixels, person) into care / ignore."""
    rule = rule or GroundTruthRule()
    rows = np.asarray(rows, np.float32).reshape(-1, 8)
    unit = REFERENCE_PX / size_px
    w = (rows[:, 3] - rows[:, 1]) * unit
    h = (rows[:, 4] - rows[:, 2]) * unit
    care = (
        (rows[:, 5] <= rule.max_dist_m)
        & (rows[:, 6] >= rule.min_pixels)
        & (h >= rule.min_height_px)
        & (w >= rule.min_width_px)
    )
    return GroundTruth(rows[care, 1:5], rows[~care, 1:5], rows[care, 5])


@dataclasses.dataclass
class Counts:
    tp: int = 0
    fp: int = 0
    fn: int = 0
    ignored: int = 0
    # per detection that was not ignored: (score, 1 for a true positive, 0 for a false positive)
    scored: list = dataclasses.field(default_factory=list)
    # per care box with a known distance: (dist_m, found)
    care_hits: list = dataclasses.field(default_factory=list)

    def __iadd__(self, other: Counts) -> Counts:
        self.tp += other.tp
        self.fp += other.fp
        self.fn += other.fn
        self.ignored += other.ignored
        self.scored += other.scored
        self.care_hits += other.care_hits
        return self

    @property
    def precision(self) -> float:
        return self.tp / (self.tp + self.fp) if self.tp + self.fp else 1.0

    @property
    def recall(self) -> float:
        return self.tp / (self.tp + self.fn) if self.tp + self.fn else 1.0

    def summary(self) -> dict:
        return {
            "precision": round(self.precision, 4),
            "recall": round(self.recall, 4),
            "tp": self.tp,
            "fp": self.fp,
            "fn": self.fn,
            "ignored": self.ignored,
        }


def match(boxes: np.ndarray, scores: np.ndarray, gt: GroundTruth) -> Counts:
    """Counts of one window: detections ``boxes`` [K,4] with ``scores`` [K] against ``gt``."""
    boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
    scores = np.asarray(scores, np.float64).reshape(-1)
    order = np.argsort(-scores, kind="stable")
    iou_care = iou_matrix(boxes, gt.care)
    iou_ign = iou_matrix(boxes, gt.ignore)
    ioa_ign = ioa_matrix(boxes, gt.ignore)
    taken = np.zeros(len(gt.care), bool)
    out = Counts()
    for k in order:
        if len(gt.care):
            cand = np.where(taken, -1.0, iou_care[k])
            j = int(np.argmax(cand))
            if cand[j] >= IOU_THRESHOLD:
                taken[j] = True
                out.tp += 1
                out.scored.append((float(scores[k]), 1))
                continue
        if len(gt.ignore) and (iou_ign[k].max() >= IOU_THRESHOLD or ioa_ign[k].max() >= 0.5):
            out.ignored += 1
            continue
        out.fp += 1
        out.scored.append((float(scores[k]), 0))
    out.fn = int((~taken).sum())
    if gt.care_dist_m is not None:
        out.care_hits = [(float(d), bool(t)) for d, t in zip(gt.care_dist_m, taken, strict=True)]
    return out


def recall_by_distance(counts: Counts, edges_m=(0.0, 2.0, 4.0, 6.0, 8.0)) -> list[dict]:
    """Recall of the care boxes in each distance bin [lo, hi)."""
    dist = np.array([d for d, _ in counts.care_hits])
    hit = np.array([h for _, h in counts.care_hits], bool)
    out = []
    for lo, hi in itertools.pairwise(edges_m):
        sel = (dist >= lo) & (dist < hi) if hi < edges_m[-1] else (dist >= lo) & (dist <= hi)
        n = int(sel.sum())
        out.append({"from_m": lo, "to_m": hi, "persons": n, "recall": float(hit[sel].mean()) if n else None})
    return out


def pr_curve(counts: Counts) -> list[dict]:
    """Precision and recall at every distinct score of ``counts`` (detections made at a low
    threshold): greedy matching in score order makes each threshold's matches a prefix."""
    n_care = counts.tp + counts.fn
    if not counts.scored:
        return []
    scored = sorted(counts.scored, key=lambda s: -s[0])
    scores = np.array([s for s, _ in scored])
    tp = np.cumsum([t for _, t in scored])
    fp = np.arange(1, len(scored) + 1) - tp
    points = []
    for i in range(len(scored)):
        if i + 1 < len(scored) and scores[i + 1] == scores[i]:
            continue
        points.append(
            {
                "threshold": float(scores[i]),
                "precision": float(tp[i] / (tp[i] + fp[i])),
                "recall": float(tp[i] / n_care) if n_care else 1.0,
            }
        )
    return points


def balanced_threshold(curve: list[dict]) -> dict:
    """The curve point with the largest min(precision, recall) (ties: the higher threshold)."""
    if not curve:
        raise ValueError("balanced_threshold: empty precision-recall curve")
    return max(curve, key=lambda p: (min(p["precision"], p["recall"]), p["threshold"]))


def run_detector(det: Detector, split: dict, limit: int | None = None, desc: str = "") -> Counts:
    """The counts of ``det`` over the first ``limit`` windows of a ``load_split`` result."""
    counts = Counts()
    n = len(split["rgb"]) if limit is None else min(limit, len(split["rgb"]))
    det.reset(0)
    for i in tqdm(range(n), desc=desc, leave=False):
        view = WindowView(split["rgb"][i], None, split["pid"][i])
        d = det.detect(view)
        counts += match(d.boxes, d.scores, ground_truth(split["boxes"][i], split["size_px"]))
    return counts
