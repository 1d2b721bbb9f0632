"""Precision / recall counting with ignore regions, on constructed boxes (hand-computed)."""

from __future__ import annotations

import numpy as np

from avsn.perception.persondet import metrics
from avsn.perception.persondet.boxes import iou_matrix


def rows(*boxes):
    """Box rows (image, x0, y0, x1, y1, dist_m, pixels, person)."""
    return np.array([(0, *b) for b in boxes], np.float32).reshape(-1, 8)


def test_iou_of_known_boxes():
    # [0,10]^2 vs [5,15]x[0,10]: intersection 50, union 150
    np.testing.assert_allclose(iou_matrix([[0, 0, 10, 10]], [[5, 0, 15, 10], [20, 20, 30, 30]]), [[1 / 3, 0]])


def test_ground_truth_rule_splits_care_and_ignore():
    gt = metrics.ground_truth(
        rows(
            (10, 10, 20, 50, 5.0, 300, 1),  # care
            (30, 10, 40, 50, 9.0, 300, 2),  # too far
            (50, 10, 60, 20, 3.0, 80, 3),  # 10 px tall: a sliver
            (70, 10, 73, 50, 3.0, 100, 1),  # 3 px wide
            (90, 10, 100, 50, 8.0, 11, 2),  # fewer than 12 pixels
        ),
        size_px=160,
    )
    np.testing.assert_array_equal(gt.care, [[10, 10, 20, 50]])
    assert len(gt.ignore) == 4


def test_ground_truth_rule_scales_with_the_window_size():
    # at 96 px, a 12 px tall box is 20 px in 160 px units: care
    gt = metrics.ground_truth(rows((10, 10, 20, 22, 5.0, 50, 1)), size_px=96)
    assert len(gt.care) == 1


def test_match_counts_hits_misses_false_positives_and_ignores():
    gt = metrics.GroundTruth(
        care=np.array([[0, 0, 10, 40], [50, 0, 60, 40], [100, 0, 110, 40]], np.float32),
        ignore=np.array([[120, 0, 130, 20]], np.float32),
    )
    dets = np.array(
        [
            [0, 0, 10, 40],  # exact hit on care 0 (score 0.9)
            [1, 0, 11, 40],  # duplicate on care 0: IoU 0.82, but care 0 is taken -> FP (0.8)
            [50, 0, 60, 15],  # IoU 15/40 = 0.375 with care 1: FP (0.7)
            [121, 2, 129, 18],  # inside the ignore box: ignored (0.6)
            [140, 0, 150, 40],  # nothing there: FP (0.5)
            [100, 0, 110, 30],  # IoU 0.75 with care 2: hit (0.4)
        ],
        np.float32,
    )
    scores = np.array([0.9, 0.8, 0.7, 0.6, 0.5, 0.4])
    c = metrics.match(dets, scores, gt)
    assert (c.tp, c.fp, c.fn, c.ignored) == (2, 3, 1, 1)
    assert c.precision == 2 / 5 and c.recall == 2 / 3
    curve = metrics.pr_curve(c)
    # scored in order: 0.9 tp, 0.8 fp, 0.7 fp, 0.5 fp, 0.4 tp (0.6 was ignored)
    assert [p["threshold"] for p in curve] == [0.9, 0.8, 0.7, 0.5, 0.4]
    np.testing.assert_allclose([p["precision"] for p in curve], [1, 1 / 2, 1 / 3, 1 / 4, 2 / 5])
    np.testing.assert_allclose([p["recall"] for p in curve], [1 / 3, 1 / 3, 1 / 3, 1 / 3, 2 / 3])


def test_higher_score_wins_the_person():
    gt = metrics.GroundTruth(np.array([[0, 0, 10, 40]], np.float32), np.zeros((0, 4), np.float32))
    dets = np.array([[0, 0, 10, 30], [0, 0, 10, 40]], np.float32)
    c = metrics.match(dets, np.array([0.3, 0.9]), gt)
    assert (c.tp, c.fp, c.fn) == (1, 1, 0)
    assert c.scored == [(0.9, 1), (0.3, 0)]


def test_empty_window_counts():
    gt = metrics.GroundTruth(np.zeros((0, 4), np.float32), np.zeros((0, 4), np.float32))
    c = metrics.match(np.zeros((0, 4)), np.zeros(0), gt)
    assert (c.tp, c.fp, c.fn, c.ignored) == (0, 0, 0, 0)
    c = metrics.match(np.array([[0, 0, 5, 5]]), np.array([0.5]), gt)
    assert c.fp == 1


def test_recall_by_distance_bins():
    gt = metrics.ground_truth(
        rows((0, 0, 10, 40, 1.0, 300, 1), (20, 0, 30, 40, 3.0, 300, 2), (40, 0, 50, 40, 8.0, 300, 3)), 160
    )
    c = metrics.match(np.array([[0, 0, 10, 40], [40, 0, 50, 40]]), np.array([0.9, 0.8]), gt)
    bins = metrics.recall_by_distance(c, edges_m=(0.0, 2.0, 4.0, 8.0))
    assert [(b["persons"], b["recall"]) for b in bins] == [(1, 1.0), (1, 0.0), (1, 1.0)]


def test_balanced_threshold_maximizes_the_smaller_of_precision_and_recall():
    curve = [
        {"threshold": 0.9, "precision": 1.0, "recall": 0.5},
        {"threshold": 0.6, "precision": 0.92, "recall": 0.88},
        {"threshold": 0.4, "precision": 0.89, "recall": 0.93},
        {"threshold": 0.1, "precision": 0.5, "recall": 1.0},
    ]
    assert metrics.balanced_threshold(curve)["threshold"] == 0.4
