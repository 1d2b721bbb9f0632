"""Opening a user's ONNX model with onnxruntime (optional extra: ``pip install 'avsn[onnx]'``)."""

from __future__ import annotations

from pathlib import Path


class OnnxUnavailable(ImportError):
    """onnxruntime is not installed."""


class OnnxModelError(ValueError):
    """The ONNX file is missing or its inputs/outputs are not what the adapter expects."""


def open_session(path: str | Path, threads: int = 1):
    """An onnxruntime CPU session on ``path`` (``threads`` intra-op threads: one core by default)."""
    try:
        import onnxruntime as ort
    except ImportError as e:
        raise OnnxUnavailable(
            "onnxruntime is not installed; the ONNX detector and depth need the optional extra: "
            "pip install 'avsn[onnx]'"
        ) from e
    path = Path(path)
    if not path.is_file():
        raise OnnxModelError(f"no ONNX model at {path}")
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = int(threads)
    opts.inter_op_num_threads = 1
    return ort.InferenceSession(str(path), sess_options=opts, providers=["CPUExecutionProvider"])


def static_hw(session, default: int) -> tuple[int, int]:
    """The model's input (H, W) when fixed in the graph, else (default, default)."""
    shape = session.get_inputs()[0].shape
    if len(shape) != 4:
        raise OnnxModelError(f"expected an NCHW image input, the model's input has shape {shape}")
    h, w = shape[2], shape[3]
    return (h if isinstance(h, int) else default, w if isinstance(w, int) else default)
