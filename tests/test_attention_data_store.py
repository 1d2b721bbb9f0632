"""The on-disk attention dataset: sample tables, reader, and a writer that refuses bad input."""

import json

import numpy as np
import pytest

from avsn.perception.attention.dataset import AttentionDataset, DatasetError, EpisodePlan
from avsn.perception.attention.dataset_writer import DatasetWriter

PLAN = [EpisodePlan(0, "island", 11, "train", 50), EpisodePlan(1, "island", 12, "val", 45)]
SETTINGS = {"worlds": ["island"], "episodes_per_world": 2}


def _frame(f: int):
    """Frame f carries its own index: rgb = f % 256, heat = (f % 100) / 100, mask = f % 2."""
    rgb = np.full((320, 320, 3), f % 256, np.uint8)
    mask = np.full((320, 320), f % 2, np.uint8)
    heat = np.full((320, 320), (f % 100) / 100, np.float32)
    box = np.array([[f, 10, f + 20, 60]], np.float32)
    return rgb, mask, heat, box


def _write_episode(writer, track_id: int):
    with writer.episode() as ep:
        for _ in range(ep.plan.num_frames):
            f = ep.first_frame + ep.num_added
            rgb, mask, heat, box = _frame(f)
            ep.add_frame(rgb, mask, heat, box, [track_id], [1.0])


def _make(root, plan=PLAN, settings=SETTINGS):
    w = DatasetWriter.open(root, plan, settings, target="ellipse", sigma_px=16.0, command="test")
    for k in range(w.episodes_done, len(plan)):
        _write_episode(w, track_id=k)
    w.finalize()
    return w


def test_samples_have_the_exact_offsets_and_never_cross_an_episode(tmp_path):
    _make(tmp_path / "ds")
    train, val = AttentionDataset(tmp_path / "ds", "train"), AttentionDataset(tmp_path / "ds", "val")
    # episode 0 = frames 0..49: t from 20 to 29; episode 1 = frames 50..94: t from 70 to 74
    assert len(train) == 10 and len(val) == 5
    offsets = np.array([-20, -15, -10, -5, 0, 20])
    np.testing.assert_array_equal(train.samples, np.arange(20, 30)[:, None] + offsets)
    np.testing.assert_array_equal(val.samples, np.arange(70, 75)[:, None] + offsets)
    m = json.loads((tmp_path / "ds" / "manifest.json").read_text())
    assert m["complete"] and m["splits"] == {"train": 10, "val": 5} and m["num_frames"] == 95
    s = val.sample(2)  # t = 72
    assert s["rgb"].shape == (5, 320, 320, 3) and s["mask"].shape == (5, 320, 320)
    assert [int(x) for x in s["rgb"][:, 0, 0, 0]] == [52, 57, 62, 67, 72]  # oldest first
    assert [int(x) for x in s["mask"][:, 5, 5]] == [0, 1, 0, 1, 0]
    assert s["target"].dtype == np.float32 and s["target"][0, 0] == pytest.approx(0.92, abs=1e-3)
    assert s["current"][0, 0] == pytest.approx(0.72, abs=1e-3)
    assert list(s["frames"]) == [52, 57, 62, 67, 72, 92]
    # boxes carry the frame, the track id and 320 px coordinates
    rows = val.frame_boxes(72)
    np.testing.assert_array_equal(rows, [[72, 1, 72, 10, 92, 60, 1]])


def test_batches_are_fixed_size_seeded_and_cover_each_sample_once(tmp_path):
    _make(tmp_path / "ds")
    ds = AttentionDataset(tmp_path / "ds", "train")
    batches = list(ds.batches(3, shuffle=True, seed=5))
    assert [b["rgb"].shape for b in batches] == [(3, 5, 320, 320, 3)] * 3  # 10 samples, last 1 dropped
    t = np.concatenate([b["frames"][:, 4] for b in batches])
    assert len(set(t.tolist())) == 9 and set(t.tolist()) <= set(range(20, 30))
    again = np.concatenate([b["frames"][:, 4] for b in ds.batches(3, shuffle=True, seed=5)])
    np.testing.assert_array_equal(t, again)
    every = list(ds.batches(4, shuffle=False, drop_last=False))
    assert [len(b["target"]) for b in every] == [4, 4, 2]
    np.testing.assert_array_equal(every[0]["rgb"][:, -1, 0, 0, 0], [20, 21, 22, 23])
    for b in every:  # stacked samples agree with sample(i)
        for j, fr in enumerate(b["frames"]):
            i = int(fr[4]) - 20
            np.testing.assert_array_equal(b["target"][j], ds.sample(i)["target"])


def test_bad_frames_are_refused_and_stored_episodes_survive(tmp_path):
    root = tmp_path / "ds"
    w = DatasetWriter.open(root, PLAN, SETTINGS, target="ellipse", sigma_px=16.0)
    _write_episode(w, 0)
    before = np.array(np.load(root / "rgb.npy", mmap_mode="r")[:50])
    manifest_before = (root / "manifest.json").read_text()
    rgb, mask, heat, box = _frame(50)
    with pytest.raises(DatasetError, match="dtype"), w.episode() as ep:
        ep.add_frame(rgb.astype(np.float32), mask, heat, box, [1], [1.0])
    with pytest.raises(DatasetError, match="shape"), w.episode() as ep:
        ep.add_frame(rgb[:160], mask, heat, box, [1], [1.0])
    with pytest.raises(DatasetError, match=r"\[0, 1\]"), w.episode() as ep:
        ep.add_frame(rgb, mask, heat * 3, box, [1], [1.0])
    with pytest.raises(DatasetError, match="unique"), w.episode() as ep:
        ep.add_frame(rgb, mask, heat, box, [0], [1.0])  # track id of an earlier episode
    with pytest.raises(DatasetError, match="not stored"), w.episode() as ep:
        ep.add_frame(rgb, mask, heat, box, [1], [1.0])  # 1 of 45 planned frames, then the block ends
    with pytest.raises(DatasetError, match="cannot finalize"):
        w.finalize()
    assert (root / "manifest.json").read_text() == manifest_before
    np.testing.assert_array_equal(np.load(root / "rgb.npy", mmap_mode="r")[:50], before)
    # other arguments into the same directory: refused, nothing touched
    with pytest.raises(DatasetError, match="same arguments"):
        DatasetWriter.open(root, PLAN, {**SETTINGS, "episodes_per_world": 3}, target="ellipse", sigma_px=16)
    assert (root / "manifest.json").read_text() == manifest_before
    # the stored episode is still readable, and the dataset can be finished
    part = AttentionDataset(root, "train", require_complete=False)
    assert len(part) == 10 and part.sample(0)["rgb"][0, 0, 0, 0] == 0
    _make(root)
    assert len(AttentionDataset(root, "val")) == 5
    np.testing.assert_array_equal(np.load(root / "rgb.npy", mmap_mode="r")[:50], before)


def test_reader_names_the_bad_root_and_what_it_expected(tmp_path):
    with pytest.raises(DatasetError, match="no such directory"):
        AttentionDataset(tmp_path / "nowhere", "train")
    with pytest.raises(DatasetError, match="no manifest"):
        AttentionDataset(tmp_path, "train")
    root = tmp_path / "ds"
    w = DatasetWriter.open(root, PLAN, SETTINGS, target="ellipse", sigma_px=16.0)
    _write_episode(w, 0)
    with pytest.raises(DatasetError, match="incomplete dataset"):
        AttentionDataset(root, "train")
    _make(root)
    with pytest.raises(DatasetError, match="split 'test'"):
        AttentionDataset(root, "test")
    m = json.loads((root / "manifest.json").read_text())
    (root / "manifest.json").write_text(json.dumps({**m, "version": 99}))
    with pytest.raises(DatasetError, match="version 99, expected 1"):
        AttentionDataset(root, "train")
    (root / "manifest.json").write_text(json.dumps(m))
    np.save(root / "mask.npy", np.zeros((95, 160, 160), np.uint8))
    with pytest.raises(
        DatasetError, match=r"mask.npy: holds uint8 \[95, 160, 160\], expected uint8 \[95, 320, 320\]"
    ):
        AttentionDataset(root, "train")
    (root / "mask.npy").unlink()
    with pytest.raises(DatasetError, match=r"mask\.npy: missing"):
        AttentionDataset(root, "train")


def test_writer_refuses_a_foreign_directory(tmp_path):
    (tmp_path / "other.txt").write_text("not ours")
    with pytest.raises(DatasetError, match="not empty"):
        DatasetWriter.open(tmp_path, PLAN, SETTINGS, target="ellipse", sigma_px=16.0)
    assert (tmp_path / "other.txt").read_text() == "not ours"
