"""HeatmapPredictor: loads weight files (refusing foreign ones) and checks its inputs."""

import numpy as np
import pytest
import torch
from attention_model_data import write_tiny_weights

from avsn.perception.attention.inference import (
    HeatmapPredictor,
    InputError,
    WeightsError,
    WeightsNotFoundError,
)


@pytest.fixture(scope="module")
def tiny_weights(tmp_path_factory):
    return write_tiny_weights(tmp_path_factory.mktemp("w") / "tiny.pt", {"step": 0})


def _inputs(t=5):
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (t, 320, 320, 3), dtype=np.uint8)
    mask = np.zeros((t, 320, 320), np.uint8)
    mask[:, 100:160, 50:80] = 1
    return rgb, mask


def test_predict_gives_a_float32_heatmap_in_unit_range(tiny_weights):
    p = HeatmapPredictor.load(tiny_weights)
    assert p.preset == "tiny" and p.config.frames == 5 and p.meta == {"step": 0}
    heat = p.predict(*_inputs())
    assert heat.shape == (320, 320) and heat.dtype == np.float32
    assert np.isfinite(heat).all() and heat.min() >= 0 and heat.max() <= 1
    # the same weights give the same prediction after a reload
    np.testing.assert_array_equal(HeatmapPredictor.load(tiny_weights).predict(*_inputs()), heat)


@pytest.mark.parametrize(
    ("rgb", "mask", "match"),
    [
        (_inputs()[0].astype(np.float32), _inputs()[1], r"rgb must be uint8 \[5,320,320,3\].*float32"),
        (_inputs(4)[0], _inputs(4)[1], r"rgb must be uint8 \[5,320,320,3\].*\[4, 320, 320, 3\]"),
        (_inputs()[0][:, :160], _inputs()[1], r"rgb must be .*\[5, 160, 320, 3\]"),
        (_inputs()[0], _inputs()[1][..., None], r"mask must be uint8 \[5,320,320\].*\[5, 320, 320, 1\]"),
        (_inputs()[0], _inputs()[1].astype(bool), r"mask must be uint8.*bool"),
        (_inputs()[0].tolist(), _inputs()[1], r"rgb must be .*got list"),
    ],
)
def test_predict_refuses_wrong_shapes_and_dtypes(tiny_weights, rgb, mask, match):
    with pytest.raises(InputError, match=match):
        HeatmapPredictor.load(tiny_weights).predict(rgb, mask)


def test_missing_foreign_and_mismatched_files_are_refused(tiny_weights, tmp_path):
    with pytest.raises(WeightsNotFoundError, match="no attention weights file"):
        HeatmapPredictor.load(tmp_path / "absent.pt")
    assert issubclass(WeightsNotFoundError, FileNotFoundError)
    with pytest.raises(WeightsError, match="preset 'tiny', expected preset 'cpu'"):
        HeatmapPredictor.load(tiny_weights, preset="cpu")
    data = torch.load(tiny_weights, weights_only=False)
    torch.save({**data, "version": 99}, tmp_path / "v99.pt")
    with pytest.raises(WeightsError, match="version 99"):
        HeatmapPredictor.load(tmp_path / "v99.pt")
    torch.save({"state": 1}, tmp_path / "foreign.pt")
    with pytest.raises(WeightsError, match="format None"):
        HeatmapPredictor.load(tmp_path / "foreign.pt")
    (tmp_path / "text.pt").write_text("not torch")
    with pytest.raises(WeightsError, match="not a readable torch file"):
        HeatmapPredictor.load(tmp_path / "text.pt")
    torch.save({**data, "net_config": {**data["net_config"], "dim": 32}}, tmp_path / "shapes.pt")
    with pytest.raises(WeightsError, match="do not match"):
        HeatmapPredictor.load(tmp_path / "shapes.pt")


def test_the_shipped_cpu_weights_load_by_default_and_predict():
    p = HeatmapPredictor.load()
    assert p.preset == "cpu" and p.config.bottleneck_px == 20 and p.source.endswith("attention_cpu.pt")
    assert p.meta["step"] > 0 and p.meta["train_config"]["batch_size"] == 8
    heat = p.predict(*_inputs())
    assert heat.shape == (320, 320) and heat.dtype == np.float32 and 0 <= heat.min() <= heat.max() <= 1
    with pytest.raises(WeightsError, match="expected preset 'paper'"):
        HeatmapPredictor.load(preset="paper")
