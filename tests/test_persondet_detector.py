"""The registered ``learned`` detector: weights loading and its errors, boxes in the caller's
window pixels (96 and 160 px), and use through Perception and the gymnasium environment."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from avsn.perception.detectors import DetectorError, available_detectors, make_detector
from avsn.perception.persondet import weights as pweights
from avsn.perception.persondet.boxes import iou_matrix, person_boxes
from avsn.perception.persondet.detector import LearnedDetector
from avsn.perception.persondet.net import NetConfig, PersonNet
from avsn.perception.pipeline import Perception
from avsn.perception.view import WindowView


def constructed_output(grid: int) -> dict[str, torch.Tensor]:
    """One peak at cell (x 5, y 10), offset (0.5, 0.25), size 2 x 6 cells: the 128 px box
    (18, 29, 26, 53)."""
    heat = torch.full((1, 1, grid, grid), -10.0)
    heat[0, 0, 10, 5] = 3.0
    log_size = torch.zeros((1, 2, grid, grid))
    log_size[0, :, 10, 5] = torch.tensor([math.log(2.0), math.log(6.0)])
    offset = torch.zeros((1, 2, grid, grid))
    offset[0, :, 10, 5] = torch.tensor([0.5, 0.25])
    return {"heat": heat, "log_size": log_size, "offset": offset}


@pytest.fixture(scope="module")
def weights_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("persondet_weights") / "w.pt"
    torch.manual_seed(0)
    pweights.save_weights(path, PersonNet(NetConfig(input_px=128)), 0.3, {"test": True})
    return path


@pytest.mark.parametrize(
    ("size", "expected"), [(96, (13.5, 21.75, 19.5, 39.75)), (160, (22.5, 36.25, 32.5, 66.25))]
)
def test_boxes_come_back_in_the_callers_window_pixels(weights_file, size, expected):
    det = LearnedDetector(weights_file)
    seen = []

    def stub(x):
        seen.append(tuple(x.shape))
        return constructed_output(32)

    det.model = stub
    out = det.detect(WindowView(np.zeros((size, size, 3), np.uint8)))
    assert seen == [(1, 3, 128, 128)]
    np.testing.assert_allclose(out.boxes, [expected], atol=1e-4)
    assert out.boxes.dtype == np.float32 and out.scores.dtype == np.float32
    np.testing.assert_allclose(out.scores, [1 / (1 + math.exp(-3.0))], atol=1e-6)


def test_registered_by_name_with_parameters(weights_file):
    assert "learned" in available_detectors()
    det = make_detector("learned", weights=str(weights_file), score_threshold=0.5)
    assert isinstance(det, LearnedDetector) and det.score_threshold == 0.5
    d = det.detect(WindowView(np.full((96, 96, 3), 128, np.uint8)))
    assert d.boxes.shape[1:] == (4,) and len(d.boxes) == len(d.scores)


def test_missing_weights_give_the_clear_error(tmp_path):
    missing = tmp_path / "nope.pt"
    with pytest.raises(pweights.WeightsError, match=r"nope\.pt not found"):
        make_detector("learned", weights=str(missing))
    assert issubclass(pweights.WeightsError, DetectorError)


def test_weights_of_another_version_or_format_are_refused(tmp_path, weights_file):
    blob = torch.load(weights_file, weights_only=True)
    torch.save(blob | {"version": pweights.VERSION + 1}, tmp_path / "v.pt")
    with pytest.raises(pweights.WeightsError, match="version"):
        LearnedDetector(tmp_path / "v.pt")
    torch.save({"state_dict": blob["state_dict"]}, tmp_path / "f.pt")
    with pytest.raises(pweights.WeightsError, match="not a avsn-persondet weights file"):
        LearnedDetector(tmp_path / "f.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    with pytest.raises(pweights.WeightsError, match="cannot read"):
        LearnedDetector(tmp_path / "junk.pt")


def test_shipped_weights_are_small_and_load():
    assert pweights.DEFAULT_WEIGHTS.is_file(), "perception/weights/person_detector.pt must ship"
    assert pweights.DEFAULT_WEIGHTS.stat().st_size < 20 * 2**20
    det = make_detector("learned")
    assert 0 < det.score_threshold < 1


def test_shipped_detector_finds_a_rendered_person_at_96_and_160_px():
    from avsn.sim.simulator import Simulator

    det = make_detector("learned")
    with Simulator("island", world_seed=10_001, windows=()) as sim:
        sim.reset(10_001)
        s = sim.rover.state
        ahead = np.array([math.cos(s.yaw), math.sin(s.yaw)])
        behind = np.array([[s.x, s.y]]) - 2.5 * ahead  # the others stand behind the camera
        xy = np.repeat(behind, sim.peds.count, axis=0)
        xy[0] = (s.x, s.y) + 4.0 * ahead
        sim.place_pedestrians(xy, np.tile([[0.0, 0.5]], (sim.peds.count, 1)))
        for size in (96, 160):
            img = sim.render_windows([2], size_px=size)[2]
            gt, ids, _ = person_boxes(img.person_id, min_pixels=12)
            gt = gt[ids == 1]
            if len(gt) == 0:
                pytest.skip("the test person is hidden in this layout")
            d = det.detect(WindowView(img.rgb))
            assert len(d) >= 1, f"{size} px: nothing found"
            assert iou_matrix(gt, d.boxes).max() >= 0.5, f"{size} px: {d.boxes} vs {gt}"


def test_learned_detector_in_perception_and_the_environment():
    import gymnasium as gym

    import avsn.envs  # noqa: F401  (registers the environments)

    p = Perception(detector="learned", depth="none")
    assert isinstance(p.detector, LearnedDetector)
    env = gym.make("avsn/Inspection-v0", detector="learned")
    try:
        obs, _ = env.reset(seed=0)
        obs, *_ = env.step(env.action_space.sample())
        assert obs["fused_image"].shape == (96, 96, 3)
        assert isinstance(env.unwrapped.perception.detector, LearnedDetector)
    finally:
        env.close()
