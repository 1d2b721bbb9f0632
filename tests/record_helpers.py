"""Shared pieces of the recording tests: a block of every dtype, sample snapshots of the pipeline's
blocks, and a recording written in this process."""

from __future__ import annotations

import numpy as np

from avsn.record.blocks_io import Captured
from avsn.runtime.layout import DTYPES, layout_from_dict, load_layout

SHAPES = [[], [3], [2, 5], [4, 3, 2]]


def every_dtype_layout():
    """A layout with one block whose fields cover every dtype the layout allows, in several shapes."""
    fields = {}
    for name in DTYPES:
        for k, shape in enumerate(SHAPES):
            fields[f"{name}_{k}"] = {"dtype": name, "shape": shape}
    data = {"version": 1, "roles": ["w"], "status_fields": {"x": {"dtype": "int32", "shape": []}},
            "blocks": {"all_dtypes": {"writer": "w", "max_age_ms": 100, "fields": fields}}}  # fmt: skip
    return layout_from_dict(data)


def random_fields(spec, rng) -> dict[str, np.ndarray]:
    out = {}
    for f in spec.fields.values():
        if f.dtype.kind == "b":
            a = rng.integers(0, 2, size=f.shape).astype(bool)
        elif f.dtype.kind in "iu":
            info = np.iinfo(f.dtype)
            a = rng.integers(info.min, info.max, size=f.shape, dtype=f.dtype, endpoint=True)
        else:  # every bit pattern of the float type, NaNs and infinities included
            raw = rng.integers(
                0, 256, size=int(np.prod(f.shape, dtype=np.int64)) * f.dtype.itemsize, dtype=np.uint8
            )
            a = raw.view(f.dtype).reshape(f.shape)
        out[f.name] = np.asarray(a, dtype=f.dtype)
    return out


def pipeline_snapshot(block: str, frame_id: int, rng, layout=None) -> Captured:
    """A plausible snapshot of one pipeline block (values in their real ranges)."""
    spec = (layout or load_layout()).blocks[block]
    fields = random_fields(spec, rng)
    if block == "robot_state":
        fields["pose"] = np.array([1.0, -2.0, 0.1, 0.0, 0.0, 0.7])
        fields["goal_xy"] = np.array([5.0, 3.0], np.float32)
    elif block == "lidar_scan":
        fields["ranges_m"] = rng.uniform(0.2, 12.0, 306).astype(np.float32)
    elif block == "world_truth":
        fields["ped_count"] = np.array(2, np.int32)
        fields["ped_xy"] = rng.uniform(-5, 5, (3, 2)).astype(np.float32)
        fields["goal_xy"] = np.array([5.0, 3.0], np.float32)
    elif block == "r1_action":
        fields["vis_window"] = np.array(3, np.int32)
    elif block == "attention_heatmap":
        fields["heatmap"] = rng.uniform(0, 1, (96, 96)).astype(np.float32)
    return Captured(block, frame_id + 1, 10_000 + frame_id, 10_500 + frame_id, frame_id, True, fields)
