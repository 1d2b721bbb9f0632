import math

import numpy as np
import pytest

from avsn.perception.attention.targets import TargetError, occupancy_heatmap


def test_isotropic_target_is_eq1_with_sigma_16():
    # one person with centroid at (100.5, 60.5): pixel (row 60, col 100) is the peak
    h = occupancy_heatmap(np.array([[90.5, 40.5, 110.5, 80.5]]), form="isotropic", sigma_px=16.0)
    assert h.shape == (320, 320) and h.dtype == np.float32
    assert h[60, 100] == pytest.approx(1.0)
    # pixel (row 60, col 116) center is (116.5, 60.5): 16 px from the centroid = one sigma
    assert h[60, 116] == pytest.approx(math.exp(-0.5), rel=1e-6)
    # (row 72, col 109): dx = 9, dy = 12, d^2 = 225
    assert h[72, 109] == pytest.approx(math.exp(-225 / (2 * 16.0**2)), rel=1e-6)


def test_ellipse_sigmas_follow_the_box_size():
    # box 40 wide x 80 tall at centroid (200, 100): sigma_x = 10, sigma_y = 20
    h = occupancy_heatmap(np.array([[180.0, 60.0, 220.0, 140.0]]), form="ellipse")
    cx, cy = 200.0, 100.0
    for row, col in [(99, 199), (99, 209), (119, 199), (129, 229), (40, 150)]:
        dx, dy = col + 0.5 - cx, row + 0.5 - cy
        want = math.exp(-0.5 * (dx / 10.0) ** 2 - 0.5 * (dy / 20.0) ** 2)
        assert h[row, col] == pytest.approx(want, rel=1e-5, abs=1e-12)


def test_max_over_persons_and_range():
    a = np.array([[10.0, 10.0, 30.0, 50.0]])
    b = np.array([[100.0, 100.0, 160.0, 220.0]])
    ha, hb = occupancy_heatmap(a), occupancy_heatmap(b)
    both = occupancy_heatmap(np.concatenate([a, b]))
    np.testing.assert_allclose(both, np.maximum(ha, hb))
    assert both.min() >= 0 and both.max() <= 1
    assert occupancy_heatmap(np.zeros((0, 4))).max() == 0


def test_bad_form_is_refused():
    with pytest.raises(TargetError, match="ellipse"):
        occupancy_heatmap(np.array([[0, 0, 10, 10]]), form="circle")
