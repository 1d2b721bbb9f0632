import numpy as np
import pytest

from avsn.perception.attention.baselines import constant_velocity, current_position
from avsn.perception.attention.dataset import AttentionDataset, EpisodePlan
from avsn.perception.attention.dataset_writer import DatasetWriter
from avsn.perception.attention.targets import occupancy_heatmap

N = 60


def _walker(f):
    """Track 0: centroid (40.5 + 3 f, 100.5 + 1 f), box 20 x 40."""
    cx, cy = 40.5 + 3 * f, 100.5 + f
    return [cx - 10, cy - 20, cx + 10, cy + 20]


STANDER = [200.0, 200.0, 230.0, 280.0]  # track 1, seen only in some frames


@pytest.fixture(scope="module")
def ds(tmp_path_factory):
    root = tmp_path_factory.mktemp("cv") / "ds"
    plan = [EpisodePlan(0, "island", 1, "val", N)]
    w = DatasetWriter.open(root, plan, {"t": 1}, target="ellipse", sigma_px=16.0)
    with w.episode() as ep:
        for f in range(N):
            boxes, ids = [_walker(f)], [0]
            if f % 7 == 0:
                boxes.append(STANDER)
                ids.append(1)
            boxes = np.array(boxes, np.float32)
            heat = occupancy_heatmap(boxes)
            ep.add_frame(
                np.zeros((320, 320, 3), np.uint8),
                np.zeros((320, 320), np.uint8),
                heat,
                boxes,
                ids,
                [1.0] * len(ids),
            )
    w.finalize()
    return AttentionDataset(root, "val")


def test_constant_velocity_puts_the_peak_where_the_linear_track_goes(ds):
    i = 5  # t = 25: the walker is at (115.5, 125.5); 20 frames later at (175.5, 145.5)
    assert ds.samples[i][4] == 25
    pred = constant_velocity(ds, i)
    assert pred.shape == (320, 320) and pred.dtype == np.float32
    row, col = np.unravel_index(np.argmax(pred), pred.shape)
    assert (row, col) == (145, 175)
    assert pred[145, 175] == pytest.approx(1.0)
    # the same Gaussian as the target of a box of the current size at the extrapolated centroid
    np.testing.assert_allclose(pred, occupancy_heatmap(np.array([_walker(45)])), atol=1e-6)
    np.testing.assert_allclose(pred, ds.sample(i)["target"], atol=2e-3)  # float16 storage


def test_a_track_seen_only_now_stands_still_and_absent_tracks_are_dropped(ds):
    i = 8  # t = 28 = 4 * 7: the stander is in frame t but in no other past frame of the sample
    assert ds.samples[i][4] == 28
    pred = constant_velocity(ds, i)
    want = occupancy_heatmap(np.array([_walker(48), STANDER]))
    np.testing.assert_allclose(pred, want, atol=1e-6)
    # t = 29: the stander is not in frame t, so it is not predicted
    np.testing.assert_allclose(
        constant_velocity(ds, 9), occupancy_heatmap(np.array([_walker(49)])), atol=1e-6
    )


def test_current_position_is_the_heat_of_frame_t(ds):
    cur = current_position(ds, 3)
    np.testing.assert_allclose(cur, occupancy_heatmap(np.array([_walker(23)])), atol=2e-3)
    np.testing.assert_array_equal(cur, ds.sample(3)["current"])
