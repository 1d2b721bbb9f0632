"""The detector dataset: boxes match the person mask, splits by world seed, resume, and the
trainer's checkpoint resume reproduces an uninterrupted run."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
import torch

from avsn import camera_model as cm
from avsn.config import from_dict
from avsn.envs import detector_data
from avsn.perception.detectors import SimDetector
from avsn.perception.persondet import data as pdata
from avsn.perception.persondet.train import TrainConfig, train
from avsn.perception.view import WindowView

SIZE = 64
CFG = pdata.DataConfig(
    worlds=("island",), train_seeds=1, val_seeds=1, train_placements=4, val_placements=2, sizes_px=(SIZE,)
)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("persondet_data")
    detector_data.generate(root, CFG)
    return root


def test_boxes_match_the_person_mask(dataset):
    split = pdata.load_split(dataset, "train", SIZE, with_mask=True)
    assert split["rgb"].shape == (20, SIZE, SIZE, 3) and split["rgb"].dtype == np.uint8
    n_boxes = 0
    sim = SimDetector(min_pixels=1)
    for pid, rows in zip(split["pid"], split["boxes"], strict=True):
        people = sorted(int(p) for p in np.unique(pid) if p > 0)
        assert sorted(rows[:, 7].astype(int).tolist()) == people
        for row in rows:
            ys, xs = np.nonzero(pid == int(row[7]))
            np.testing.assert_array_equal(row[1:5], [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1])
            assert row[6] == len(xs)
        sim_boxes = sim.detect(WindowView(np.zeros((SIZE, SIZE, 3), np.uint8), None, pid)).boxes
        np.testing.assert_array_equal(np.sort(sim_boxes, axis=0), np.sort(rows[:, 1:5], axis=0))
        n_boxes += len(rows)
    assert n_boxes > 0


def test_box_height_is_bounded_by_the_distance(dataset):
    """A whole 1.75 m person at d m is f * 1.75 / d px tall; truncated or occluded ones less."""
    f_px = (SIZE / 2) / math.tan(math.radians(cm.WINDOW_FOV_DEG / 2))
    for split in ("train", "val"):
        for rows in pdata.load_split(dataset, split, SIZE)["boxes"]:
            for row in rows:
                assert row[5] > 0
                assert (row[4] - row[2]) <= 1.15 * f_px * 1.75 / row[5] + 2


def test_splits_are_by_world_seed(dataset):
    train = pdata.load_split(dataset, "train", SIZE)
    val = pdata.load_split(dataset, "val", SIZE)
    assert set(train["world_seed"]) == {0}
    assert set(val["world_seed"]) == {pdata.VAL_SEED_BASE}
    assert len(val["rgb"]) == 10 and set(val["window"]) == {0, 1, 2, 3, 4}


def test_rerun_resumes_and_another_config_is_refused(dataset):
    shards = sorted((dataset / "shards").glob("*.npz"))
    stamps = [os.stat(p).st_mtime_ns for p in shards]
    (shards[0]).unlink()
    detector_data.generate(dataset, CFG)
    assert [os.stat(p).st_mtime_ns for p in shards[1:]] == stamps[1:]
    assert shards[0].exists()
    with pytest.raises(pdata.DatasetError, match="another config"):
        detector_data.generate(dataset, pdata.DataConfig(worlds=("island",), train_seeds=2, sizes_px=(SIZE,)))
    with pytest.raises(pdata.DatasetError, match="no manifest"):
        pdata.load_split(dataset / "nothing", "train", SIZE)


def test_training_resume_reproduces_the_uninterrupted_run(dataset, tmp_path):
    torch.set_num_threads(1)
    net = {"input_px": SIZE, "widths": [8, 8, 16, 16], "head_width": 8}
    cfg = from_dict(
        TrainConfig,
        {"steps": 4, "batch_size": 4, "warmup_steps": 1, "sizes_px": [SIZE], "net": net, "val_images": 4},
    )
    straight = train(dataset, tmp_path / "a", cfg)
    assert train(dataset, tmp_path / "b", cfg, stop_at=2) is None
    resumed = train(dataset, tmp_path / "b", cfg)
    a = torch.load(straight, weights_only=True)["state_dict"]
    b = torch.load(resumed, weights_only=True)["state_dict"]
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=0, atol=0)


def test_rectified_fisheye_windows_have_boxes_from_their_own_mask(tmp_path):
    cfg = pdata.DataConfig(
        worlds=("island",), train_seeds=1, val_seeds=0, train_placements=2, sizes_px=(), rectified=True
    )
    detector_data.generate(tmp_path, cfg)
    assert pdata.window_keys(tmp_path) == ["fish160"]
    split = pdata.load_split(tmp_path, "train", "fish160", with_mask=True)
    assert split["size_px"] == 160 and split["rgb"].shape == (10, 160, 160, 3)
    for pid, rows in zip(split["pid"], split["boxes"], strict=True):
        for row in rows:
            ys, xs = np.nonzero(pid == int(row[7]))
            np.testing.assert_array_equal(row[1:5], [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1])
