"""The ONNX adapters with tiny models that the tests export themselves (torch.onnx, no weights).

Skipped, saying why, when the optional extra is missing: pip install -e '.[onnx]'.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

try:
    import onnxruntime  # noqa: F401
except ImportError:
    pytest.skip(
        "onnxruntime is not installed (optional extra: pip install -e '.[onnx]')", allow_module_level=True
    )

import torch

from avsn.perception.depth import make_depth
from avsn.perception.detectors import make_detector
from avsn.perception.onnx_runtime import OnnxModelError
from avsn.perception.view import WindowView


class ConstantHead(torch.nn.Module):
    """Returns a fixed tensor whatever the image (0 * input keeps the input in the graph)."""

    def __init__(self, out: np.ndarray):
        super().__init__()
        self.register_buffer("out", torch.from_numpy(out))

    def forward(self, x):
        return self.out + 0.0 * x.mean()


def export(module, path, hw):
    # the TorchScript exporter: no onnxscript needed (torch >= 2.9 warns that it is the legacy one)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            module.eval(), (torch.zeros(1, 3, *hw),), str(path), input_names=["images"],
            output_names=["output0"], dynamo=False,
        )  # fmt: skip
    return str(path)


def yolo_v8_output(rows):
    """[1, 4 + 2 classes, N] from rows (cx, cy, w, h, person score, other score), padded with
    empty candidates to N = 32 (real exports have thousands, which is how the layout is told)."""
    a = np.zeros((32, 6), np.float32)
    a[: len(rows)] = rows
    return a.T[None].copy()


@pytest.fixture
def window():
    return WindowView(np.full((160, 160, 3), 90, np.uint8))


def test_yolo_export_is_decoded_suppressed_and_scaled_to_window_pixels(tmp_path, window):
    rows = [
        (32, 32, 16, 32, 0.9, 0.0),  # person: window box (60, 40, 100, 120) at scale 64/160
        (33, 33, 16, 32, 0.8, 0.0),  # the same person again: suppressed
        (10, 50, 8, 8, 0.1, 0.95),  # another class: ignored
        (50, 12, 8, 16, 0.6, 0.0),  # a second person
    ]
    model = export(ConstantHead(yolo_v8_output(rows)), tmp_path / "yolo.onnx", (64, 64))
    det = make_detector("onnx-yolo", model=model, conf_threshold=0.3)
    d = det.detect(window)
    assert d.scores.tolist() == pytest.approx([0.9, 0.6])
    assert d.boxes[0].tolist() == pytest.approx([60, 40, 100, 120], abs=1e-4)
    assert d.boxes[1].tolist() == pytest.approx([115, 10, 135, 50], abs=1e-4)
    assert len(make_detector("onnx-yolo", model=model, conf_threshold=0.95).detect(window)) == 0


def test_yolo_v5_layout_multiplies_objectness(tmp_path, window):
    out = np.array([[[32, 32, 16, 32, 0.5, 0.9, 0.1]]], np.float32)  # [1, N=1, 5 + 2]
    model = export(ConstantHead(out), tmp_path / "yolo5.onnx", (64, 64))
    d = make_detector("onnx-yolo", model=model, layout="v5", conf_threshold=0.3).detect(window)
    assert d.scores.tolist() == pytest.approx([0.45])


def test_letterbox_of_a_non_square_model_input(tmp_path, window):
    # input 64 high x 128 wide: the square window is scaled by 0.4 and padded by 32 px left/right
    model = export(
        ConstantHead(yolo_v8_output([(64, 32, 16, 32, 0.9, 0.0)])), tmp_path / "wide.onnx", (64, 128)
    )
    d = make_detector("onnx-yolo", model=model).detect(window)
    assert d.boxes[0].tolist() == pytest.approx([60, 40, 100, 120], abs=1e-4)


def test_metric_depth_export_is_resized_to_the_window(tmp_path, window):
    ramp = np.repeat(np.linspace(1.0, 8.0, 56, dtype=np.float32)[:, None], 56, axis=1)[None]  # [1,56,56]
    model = export(ConstantHead(ramp), tmp_path / "depth.onnx", (56, 56))
    depth = make_depth("onnx", model=model)
    d = depth.depth_m(window)
    assert d.shape == (160, 160) and d.dtype == np.float32
    assert d[0].mean() == pytest.approx(1.0, abs=0.1) and d[-1].mean() == pytest.approx(8.0, abs=0.1)
    assert np.all(np.diff(d[:, 80]) >= -1e-5), "depth grows down the image, as in the model's map"
    inv = make_depth("onnx", model=model, output="disparity", disparity_scale=4.0).depth_m(window)
    assert inv[0, 0] == pytest.approx(4.0 / d[0, 0], rel=1e-3)


def test_missing_model_is_a_clear_error(tmp_path):
    with pytest.raises(OnnxModelError, match="no ONNX model"):
        make_detector("onnx-yolo", model=str(tmp_path / "nope.onnx"))
