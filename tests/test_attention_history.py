"""Time-offset history selection (paper 3.1 offsets) and the heat source's model rate."""

import numpy as np
import pytest

from avsn.perception.attention.heat_source import AttentionHeat
from avsn.perception.attention.history import FrameHistory, HistoryError
from avsn.perception.detectors import SimDetector
from avsn.perception.view import WindowView


def _frame(k):
    return np.full((4, 4, 3), k, np.uint8), np.zeros((4, 4), np.uint8)


def test_irregular_frame_times_pick_the_nearest_frame_to_each_offset():
    # a camera at roughly 10 Hz with jitter and two dropped frames (near 0.6 s and 1.5 s)
    times = [0.0, 0.09, 0.21, 0.28, 0.41, 0.52, 0.73, 0.79, 0.91, 1.02, 1.13, 1.19, 1.31, 1.42,
             1.62, 1.71, 1.80, 1.93, 2.02, 2.11, 2.49]  # fmt: skip
    h = FrameHistory(tolerance_s=0.1)
    for k, t in enumerate(times):
        h.push(t, *_frame(k), tag=k)
    pick = h.select()
    # newest 2.49: targets 0.49, 0.99, 1.49, 1.99, 2.49 -> nearest 0.52, 1.02, 1.42 (not 1.62), 2.02, 2.49
    assert pick.times_s == (0.52, 1.02, 1.42, 2.02, 2.49)
    assert pick.tags == (5, 9, 13, 18, 20)
    assert [int(x) for x in pick.rgb[:, 0, 0, 0]] == [5, 9, 13, 18, 20]
    assert pick.rgb.shape == (5, 4, 4, 3) and pick.mask.shape == (5, 4, 4)


def test_history_is_not_full_until_it_spans_two_seconds_and_a_gap_empties_it():
    h = FrameHistory(tolerance_s=0.06)
    for k in range(20):  # 0.0 .. 1.9 s: the -2.0 s frame is missing
        h.push(k * 0.1, *_frame(k))
        assert h.select() is None
    h.push(2.0, *_frame(20))
    assert h.select().times_s == pytest.approx((0.0, 0.5, 1.0, 1.5, 2.0))
    h.push(2.8, *_frame(28))  # a stall: the -0.5 s target (2.3 s) has no frame nearer than 0.3 s
    assert h.select() is None


def test_old_frames_are_dropped_and_time_must_increase():
    h = FrameHistory()
    for k in range(100):
        h.push(k * 0.1, *_frame(k % 200))
    assert len(h) <= 23  # 2.0 s of history plus the tolerance, plus one older candidate
    with pytest.raises(HistoryError, match="not after"):
        h.push(5.0, *_frame(0))
    with pytest.raises(HistoryError, match="increasing"):
        FrameHistory(offsets_s=(0.0, -0.5))


class MaskMeanPredictor:
    """A stand-in model: the heatmap is the per-pixel mean of the T masks (checks what it was fed)."""

    def __init__(self):
        self.calls = []

    def predict(self, rgb, mask):
        self.calls.append((rgb.shape, mask.shape))
        return mask.astype(np.float32).mean(axis=0)


def _view(person_left_px):
    rgb = np.zeros((160, 160, 3), np.uint8)
    ids = np.zeros((160, 160), np.uint8)
    ids[60:100, person_left_px : person_left_px + 20] = 1
    return WindowView(rgb, None, ids)


def test_heat_source_runs_at_its_period_once_the_history_is_full():
    pred = MaskMeanPredictor()
    heat = AttentionHeat(pred, SimDetector(), period_s=0.2)
    ran = [heat.update(round(k * 0.1, 6), _view(10 + 2 * k)) for k in range(26)]
    # the first run needs the -2.0 s frame (t = 2.0 s, frame 20); then every 0.2 s
    assert [k for k, r in enumerate(ran) if r] == [20, 22, 24]
    assert pred.calls[0] == ((5, 320, 320, 3), (5, 320, 320))
    # frames 4, 9, 14, 19, 24 fed the last run: box columns 10+2k .. 30+2k in 160 px = x2 at 320 px
    last = heat.heatmap
    for k in (4, 9, 14, 19, 24):
        assert last[160, 2 * (10 + 2 * k)] > 0
    assert last[160, 2 * (10 + 2 * 24) + 39] == pytest.approx(0.2)  # only the newest box reaches here
    assert heat.heatmap96.shape == (96, 96) and heat.density.shape == (192,)
    assert heat.density.sum() == pytest.approx(2 * heat.heatmap96.sum(), rel=1e-5)


def test_heat_source_restarts_when_the_clock_goes_back():
    heat = AttentionHeat(MaskMeanPredictor(), SimDetector(), period_s=0.0)
    for k in range(21):
        heat.update(k * 0.1, _view(10))
    assert heat.heatmap is not None
    heat.update(0.0, _view(10))  # a new episode
    assert heat.heatmap is None and len(heat.history) == 1


def test_model_keeps_its_rate_on_jittery_frames():
    # frames every 103 ms +- 5 ms (a sim that does not quite keep 10 Hz): 5 Hz on average, not one run
    # every third frame whenever two frame gaps add up to a hair under 0.2 s
    rng = np.random.default_rng(0)
    times = np.cumsum(0.103 + rng.uniform(-0.005, 0.005, 600))
    heat = AttentionHeat(MaskMeanPredictor(), SimDetector(), period_s=0.2, tolerance_s=0.075)
    runs = [t for t in times if heat.update(float(t), _view(10))]
    span = runs[-1] - runs[0]
    assert len(runs) - 1 == pytest.approx(span / 0.2, abs=1.5)
    assert min(np.diff(runs)) > 0.09  # never two runs on one frame gap's worth of time
