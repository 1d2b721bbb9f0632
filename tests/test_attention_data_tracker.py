import numpy as np

from avsn.perception.attention.tracker import CentroidTracker


def _box(cx, cy, w=20.0, h=50.0):
    return [cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2]


def test_crossing_trajectories_keep_their_ids():
    # A walks right, B walks left on the same row: they meet at x = 160 at frame 20
    tr = CentroidTracker()
    seen = {"A": set(), "B": set()}
    for k in range(41):
        xa, xb = 60 + 5 * k, 260 - 5 * k
        ids = tr.update(np.array([_box(xa, 150), _box(xb, 154)]))
        seen["A"].add(int(ids[0]))
        seen["B"].add(int(ids[1]))
    assert len(seen["A"]) == 1 and len(seen["B"]) == 1 and seen["A"] != seen["B"]


def test_parallel_trajectories_and_detection_order():
    tr = CentroidTracker()
    first = tr.update(np.array([_box(50, 100), _box(50, 200)]))
    for k in range(1, 20):
        boxes = np.array([_box(50 + 4 * k, 100), _box(50 + 4 * k, 200)])
        # every other frame the detector lists them in another order: ids follow the people
        ids = tr.update(boxes[::-1])[::-1] if k % 2 else tr.update(boxes)
        assert list(ids) == list(first)


def test_gaps_within_max_missed_are_bridged_and_longer_ones_are_not():
    tr = CentroidTracker(max_missed=3)
    a = tr.update(np.array([_box(100, 100)]))[0]
    tr.update(np.array([_box(103, 100)]))
    for _ in range(3):  # missed 3 frames, the person keeps walking
        tr.update(np.zeros((0, 4)))
    assert tr.update(np.array([_box(115, 100)]))[0] == a
    for _ in range(4):
        tr.update(np.zeros((0, 4)))
    assert tr.update(np.array([_box(130, 100)]))[0] != a


def test_far_detection_starts_a_new_track_and_ids_are_unique():
    tr = CentroidTracker(first_id=7)
    a = tr.update(np.array([_box(30, 100)]))[0]
    b = tr.update(np.array([_box(290, 100)]))[0]
    assert a == 7 and b == 8
    tr.reset()
    assert tr.update(np.array([_box(30, 100)]))[0] == 9
