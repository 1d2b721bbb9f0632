"""Fusion channels on constructed inputs, the heat vector, quantization, and the sim detector."""

from __future__ import annotations

import math

import numpy as np
import pytest

from avsn.perception.depth import depth_to_unit, make_depth
from avsn.perception.detectors import DetectorError, SimDetector, make_detector
from avsn.perception.fusion import (
    Z_RANGE,
    Fuser,
    FusionStats,
    dequantize,
    heat_in_window,
    heat_vector,
    load_stats,
    quantize,
)
from avsn.perception.view import Detections, WindowView

IDENTITY = FusionStats(mean=(0.0, 0.0, 0.0), std=(1.0, 1.0, 1.0))


def view(size=96, value=200):
    return WindowView(np.full((size, size, 3), value, np.uint8), np.full((size, size), 3.0, np.float32))


def test_box_of_known_place_turns_exactly_its_pixels_to_minus_one():
    fuser = Fuser(stats=IDENTITY)
    dets = Detections(np.array([[10, 20, 30, 50]], np.float32), np.ones(1, np.float32))
    raw = fuser.raw_channels(view(), dets, None, 2)
    gray = raw[..., 0]
    inside = np.zeros((96, 96), bool)
    inside[20:50, 10:30] = True
    assert np.all(gray[inside] == -1.0)
    assert np.allclose(gray[~inside], 200 * 2 / 255 - 1)


def test_uniform_image_has_no_edges_but_detection_borders_survive_downsampling():
    fuser = Fuser(stats=IDENTITY)
    dets = Detections(np.array([[40, 40, 120, 140]], np.float32), np.ones(1, np.float32))
    raw = fuser.raw_channels(view(size=160), Detections.empty(), None, 2)
    assert np.all(raw[..., 1] == 0.0), "a flat image has zero Sobel magnitude"
    raw = fuser.raw_channels(view(size=160), dets, None, 2)
    edges = raw[..., 1]
    s = 96 / 160  # the box in fused pixels: x 24..72, y 24..84
    x0, y0, x1, y1 = (round(v * s) for v in (40, 40, 120, 140))
    # every side of the border still reads (close to) 1 after the bilinear resize
    assert edges[y0 + 1, x0 + 5 : x1 - 5].min() > 0.9  # top
    assert edges[y1 - 1, x0 + 5 : x1 - 5].min() > 0.9  # bottom
    assert edges[y0 + 5 : y1 - 5, x0 + 1].min() > 0.9  # left
    assert edges[y0 + 5 : y1 - 5, x1 - 1].min() > 0.9  # right
    assert edges[y0 + 10 : y1 - 10, x0 + 10 : x1 - 10].max() == 0.0  # inside stays empty
    assert edges[:, : x0 - 2].max() == 0.0  # nothing outside the box


def test_sobel_of_a_step_edge():
    img = np.zeros((96, 96, 3), np.uint8)
    img[:, 48:] = 255
    raw = Fuser(stats=IDENTITY).raw_channels(WindowView(img), Detections.empty(), None, 2)
    # a unit step: the 3x3 Sobel gives 4 on the two columns beside it, 0 elsewhere
    assert raw[10, 47, 1] == pytest.approx(1.0) and raw[10, 48, 1] == pytest.approx(1.0)
    assert raw[10, 40, 1] == 0.0 and raw[10, 60, 1] == 0.0


def test_depth_0_and_10_m_map_to_minus_one_and_plus_one():
    d = np.array([0.0, 2.5, 5.0, 10.0, 25.0, -1.0], np.float32)
    assert np.allclose(depth_to_unit(d), [-1.0, -0.5, 0.0, 1.0, 1.0, -1.0])
    fuser = Fuser(stats=IDENTITY)
    depth = np.zeros((96, 96), np.float32)
    depth[:, 48:] = 10.0
    raw = fuser.raw_channels(view(), Detections.empty(), depth, 2)
    assert np.all(raw[:, :47, 2] == -1.0) and np.all(raw[:, 49:, 2] == 1.0)
    assert np.all(depth_to_unit(None, (4, 4)) == 0.0)


def test_standardization_uses_the_statistics_then_quantizes():
    stats = FusionStats(mean=(0.5, 0.0, -1.0), std=(0.25, 1.0, 2.0))
    raw = np.zeros((96, 96, 3), np.float32)
    raw[..., 0] = 0.5  # z = 0 -> 128 (127.5 rounds to even)
    raw[..., 1] = Z_RANGE  # z = +4 -> 255
    raw[..., 2] = -1.0 - 2 * 2.0  # z = -2 -> 127.5 - 63.75 = 63.75 -> 64
    q = Fuser(stats=stats).normalize(raw)
    assert q.dtype == np.uint8
    assert np.all(q[..., 0] == 128) and np.all(q[..., 1] == 255) and np.all(q[..., 2] == 64)
    z = np.linspace(-Z_RANGE, Z_RANGE, 1000, dtype=np.float32)
    assert np.abs(dequantize(quantize(z)) - z).max() <= Z_RANGE / 255 + 1e-6


def test_packaged_statistics_load_and_name_their_command():
    stats = load_stats()
    assert stats.frames > 1000 and "avsn.envs.fusion_stats" in stats.command
    assert all(s > 0 for s in stats.std)


def test_heat_vector_is_column_then_row_sums():
    h = np.zeros((96, 96), np.float32)
    h[10, 70] = 1.0  # row 10, column 70
    h[:, 5] = 0.5  # column 5: 96 * 0.5 = 48
    v = heat_vector(h)
    assert v.shape == (192,) and v.dtype == np.float32
    assert v[70] == 1.0 and v[5] == 48.0 and v[6] == 0.0
    assert v[96 + 10] == 1.0 + 0.5 and v[96 + 11] == 0.5
    assert v[:96].sum() == pytest.approx(h.sum()) and v[96:].sum() == pytest.approx(h.sum())
    assert np.all(heat_vector(None) == 0.0)


def test_center_heatmap_reprojects_into_overlapping_windows_only():
    f = 48 / math.tan(math.radians(20))
    c = 47.5
    h = np.zeros((96, 96), np.float32)
    u_center = round(c - f * math.tan(math.radians(15)))  # a spot 15 deg left of the center axis
    h[44:52, u_center - 1 : u_center + 2] = 1.0
    assert np.array_equal(heat_in_window(h, 2), h)
    w3 = heat_in_window(h, 3)  # window 3 looks 30 deg left: the spot is 15 deg right of its axis
    col = int(np.argmax(w3[48]))
    assert col == pytest.approx(c + f * math.tan(math.radians(15)), abs=1.5)
    assert heat_in_window(h, 1).max() == 0.0  # the right window does not overlap a left spot
    assert heat_in_window(np.ones((96, 96), np.float32), 4).max() == 0.0  # 40..80 deg: no overlap
    # heat enters channel 1 by maximum
    raw = Fuser(stats=IDENTITY).raw_channels(view(), Detections.empty(), None, 3, heatmap=h)
    assert raw[48, col, 1] == pytest.approx(w3[48, col])


def test_sim_detector_boxes_from_the_person_mask():
    pid = np.zeros((160, 160), np.uint8)
    pid[10:20, 30:50] = 1  # person 1: rows 10..19, columns 30..49
    pid[100:140, 5:9] = 2
    pid[150, 150] = 3  # one pixel: below min_pixels
    v = WindowView(np.zeros((160, 160, 3), np.uint8), None, pid)
    d = SimDetector().detect(v)
    assert d.boxes.tolist() == [[30, 10, 50, 20], [5, 100, 9, 140]]
    assert d.scores.tolist() == [1.0, 1.0]
    assert len(SimDetector(miss_prob=1.0).detect(v)) == 0
    a = SimDetector(jitter_frac=0.1, seed=4).detect(v)
    b = SimDetector(jitter_frac=0.1, seed=4).detect(v)
    assert np.array_equal(a.boxes, b.boxes) and not np.array_equal(a.boxes, d.boxes)
    with pytest.raises(DetectorError, match="person mask"):
        SimDetector().detect(WindowView(np.zeros((8, 8, 3), np.uint8)))


def test_unknown_names_list_the_known_ones():
    with pytest.raises(DetectorError, match="hog"):
        make_detector("yolo9000")
    with pytest.raises(ValueError, match="sim"):
        make_depth("lidar")


def test_hog_detector_runs_and_finds_nobody_in_a_flat_image():
    d = make_detector("hog").detect(view(size=160, value=90))
    assert d.boxes.shape == (0, 4) and d.scores.shape == (0,)
