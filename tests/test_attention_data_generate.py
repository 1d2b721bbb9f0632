"""avsn-dataset attention on a tiny dataset: resume gives the same arrays, other arguments are refused."""

import json

import numpy as np
import pytest

from avsn.envs import attention_dataset_cli as dataset_cli
from avsn.envs.attention_generate import GenerationSettings, generate, open_writer
from avsn.perception.attention.dataset import AttentionDataset
from avsn.perception.attention.frames import box_mask
from avsn.perception.attention.targets import occupancy_heatmap

ARGS = ["--worlds", "island", "--episodes-per-world", "2", "--seconds-per-episode", "4.5", "--seed", "4"]
SETTINGS = GenerationSettings(worlds=("island",), episodes_per_world=2, seconds_per_episode=4.5, seed=4)
ARRAYS = ("rgb.npy", "mask.npy", "heat.npy", "boxes.npy", "samples_train.npy", "samples_val.npy")


class Interrupt(Exception):
    pass


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    root = tmp_path_factory.mktemp("gen") / "whole"
    assert dataset_cli.main(["--out", str(root), *ARGS, "--no-progress"]) == 0
    return root


def test_resume_after_an_interruption_gives_the_same_dataset(whole, tmp_path):
    root = tmp_path / "resumed"
    count = {"n": 0}

    def stop_in_episode_two():
        count["n"] += 1
        if count["n"] == 60:  # episode 0 is frames 0..44; stop inside episode 1
            raise Interrupt

    with pytest.raises(Interrupt):
        generate(open_writer(root, SETTINGS), SETTINGS, on_frame=stop_in_episode_two)
    m = json.loads((root / "manifest.json").read_text())
    assert not m["complete"] and [e["id"] for e in m["episodes"]] == [0]
    with pytest.raises(Exception, match="incomplete"):
        AttentionDataset(root, "train")

    writer = open_writer(root, SETTINGS)
    assert writer.next_first_frame == 45
    resumed = {"n": 0}
    generate(writer, SETTINGS, on_frame=lambda: resumed.__setitem__("n", resumed["n"] + 1))
    assert resumed["n"] == 45  # only the unfinished episode was recorded again
    for name in ARRAYS:
        np.testing.assert_array_equal(np.load(root / name), np.load(whole / name), err_msg=name)
    a = json.loads((root / "manifest.json").read_text())
    b = json.loads((whole / "manifest.json").read_text())
    assert {k: v for k, v in a.items() if k != "command"} == {k: v for k, v in b.items() if k != "command"}


def test_generated_frames_follow_the_contract(whole):
    m = json.loads((whole / "manifest.json").read_text())
    assert m["complete"] and m["num_frames"] == 90 and m["target"] == "ellipse"
    assert [(e["world"], e["split"], e["first_frame"]) for e in m["episodes"]] == [
        ("island", "train", 0),
        ("island", "val", 45),
    ]
    assert m["splits"] == {"train": 5, "val": 5}
    ds = AttentionDataset(whole, "val")
    boxes = ds.boxes
    assert len(boxes) > 0, "the vantage point should show the island's pedestrians"
    for f in range(0, 90, 7):  # mask and heat are the contract's functions of the stored boxes
        rows = ds.frame_boxes(f)
        np.testing.assert_array_equal(ds.arrays["mask"][f], box_mask(rows[:, 2:6] / 2, window_px=160))
        np.testing.assert_allclose(ds.arrays["heat"][f], occupancy_heatmap(rows[:, 2:6]), atol=1e-3)
    # track ids are unique over the dataset: no id is used in both episodes
    ids0 = set(boxes[boxes[:, 0] < 45, 1].tolist())
    ids1 = set(boxes[boxes[:, 0] >= 45, 1].tolist())
    assert not ids0 & ids1


def test_other_arguments_into_the_same_directory_are_refused(whole, capsys):
    before = (whole / "manifest.json").read_text()
    args = [a if a != "4" else "5" for a in ARGS]  # another seed
    assert dataset_cli.main(["--out", str(whole), *args, "--no-progress"]) == 2
    assert "same arguments" in capsys.readouterr().err
    assert (whole / "manifest.json").read_text() == before
    # the same arguments again: nothing to record, the dataset stays as it is
    assert dataset_cli.main(["--out", str(whole), *ARGS, "--no-progress"]) == 0
    m = json.loads(before)
    assert json.loads((whole / "manifest.json").read_text())["episodes"] == m["episodes"]
