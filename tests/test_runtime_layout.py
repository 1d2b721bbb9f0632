"""shm_layout.yaml and its loader: every bad declaration is a LayoutError naming block and field."""

from __future__ import annotations

import itertools
import textwrap

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from avsn.runtime.layout import (
    CACHE_LINE,
    DTYPES,
    HEADER_SIZE,
    SLOT_META_SIZE,
    LayoutError,
    build_block_spec,
    layout_from_dict,
    load_layout,
)


def test_repository_layout_declares_the_whole_pipeline_with_contract_shapes():
    layout = load_layout("shm_layout.yaml")
    b = layout.blocks
    for name in ("camera_raw", "fisheye_frame"):
        assert b[name].fields["rgb"].shape == (640, 640, 3) and b[name].fields["rgb"].dtype == np.uint8
        assert b[name].fields["depth_m"].shape == (640, 640) and b[name].fields["depth_m"].dtype == np.float32
        assert b[name].fields["person_id"].shape == (640, 640)
    assert b["lidar_scan"].fields["ranges_m"].shape == (306,)
    assert b["attention_heatmap"].fields["heatmap"].shape == (96, 96)
    assert b["attention_heatmap"].fields["density"].shape == (192,)
    obs = b["r1_observation"].fields
    assert {k: (v.dtype.name, v.shape) for k, v in obs.items()} == {
        "fused_image": ("uint8", (96, 96, 3)),
        "heat_vector": ("float32", (192,)),
        "vis_window": ("int32", ()),
        "imu": ("float32", (3,)),
        "target": ("float32", (2,)),
        "velocities": ("float32", (2,)),
        "inputs_fresh": ("uint8", ()),  # fusion: which inputs were fresh (bit mask)
    }
    assert b["r1_action"].fields["answered_frame_id"].dtype == np.int64
    assert b["r1_action"].fields["pan"].dtype == np.int8
    assert b["world_truth"].fields["ped_xy"].shape == (3, 2)
    for role in ("sim", "frame_acquisition", "attention_inference", "fusion", "rl"):
        assert b[f"status_{role}"].writer == role
    assert b["control"].writer == "supervisor"
    writers = {"camera_raw": "sim", "robot_state": "sim", "lidar_scan": "sim", "world_truth": "sim",
               "fisheye_frame": "frame_acquisition", "attention_heatmap": "attention_inference",
               "r1_observation": "fusion", "r1_action": "rl"}  # fmt: skip
    for name, writer in writers.items():
        assert b[name].writer == writer and b[name].max_age_ms > 0
    # 28449 B of fields: 96*96*3 + 192*4 + 4 + 3*4 + 2*4 + 2*4 + 1
    assert b["r1_observation"].payload_bytes == 96 * 96 * 3 + 192 * 4 + 4 + 12 + 8 + 8 + 1


def _write(tmp_path, text):
    p = tmp_path / "layout.yaml"
    p.write_text(textwrap.dedent(text))
    return p


GOOD = """
version: 1
blocks:
  a:
    writer: w
    max_age_ms: 100
    fields:
      x: {dtype: float32, shape: [3]}
"""


def test_minimal_layout_loads(tmp_path):
    layout = load_layout(_write(tmp_path, GOOD))
    assert list(layout.blocks) == ["a"]


@pytest.mark.parametrize(
    "text, block, field, words",
    [
        (GOOD.replace("float32", "float31"), "a", "x", "unknown dtype"),
        (GOOD.replace("[3]", "[3, -1]"), "a", "x", "bad shape"),
        (GOOD.replace("[3]", "[2.5]"), "a", "x", "bad shape"),
        (GOOD.replace("[3]", "three"), "a", "x", "bad shape"),
        (GOOD.replace("    writer: w\n", ""), "a", None, "missing writer"),
        (GOOD.replace("max_age_ms: 100", "max_age_ms: -1"), "a", None, "max_age_ms"),
        (GOOD.replace("version: 1", "version: 2"), None, None, "wrong layout version"),
        (GOOD + "      x: {dtype: int8, shape: []}\n", "a", "x", "duplicate field"),
        (GOOD + "  a:\n    writer: v\n    max_age_ms: 5\n    fields: {y: {dtype: int8, shape: []}}\n",
         "a", None, "duplicate block"),
        (GOOD.replace("shape: [3]", "shape: [3], unit: m"), "a", "x", "unknown key"),
    ],
)  # fmt: skip
def test_bad_declarations_name_block_and_field(tmp_path, text, block, field, words):
    with pytest.raises(LayoutError) as info:
        load_layout(_write(tmp_path, text))
    e = info.value
    assert words in str(e)
    assert e.block == block and e.field == field
    if block:
        assert f"block '{block}'" in str(e)
    if field:
        assert f"field '{field}'" in str(e)


def test_malformed_yaml_is_a_layout_error(tmp_path):
    with pytest.raises(LayoutError, match="malformed YAML"):
        load_layout(_write(tmp_path, "version: 1\nblocks: {a: [\n"))


def test_status_block_clashing_with_a_declared_block_is_refused():
    data = {
        "version": 1,
        "roles": ["r"],
        "status_fields": {"state": {"dtype": "int32", "shape": []}},
        "blocks": {
            "status_r": {"writer": "r", "max_age_ms": 1, "fields": {"a": {"dtype": "int8", "shape": []}}}
        },
    }
    with pytest.raises(LayoutError, match="duplicate block"):
        layout_from_dict(data)


def test_extended_layout_adds_blocks_and_status_blocks_and_round_trips():
    layout = load_layout()
    more = layout.extended(
        {"extra": {"writer": "src", "max_age_ms": 50, "fields": {"v": {"dtype": "int64", "shape": [4]}}}},
        roles=["src"],
    )
    assert "extra" in more.blocks and more.blocks["status_src"].writer == "src"
    again = layout_from_dict(more.to_dict())
    assert {n: s.layout_hash for n, s in again.blocks.items()} == {
        n: s.layout_hash for n, s in more.blocks.items()
    }
    with pytest.raises(LayoutError, match="duplicate block"):
        layout.extended({"camera_raw": {"writer": "x", "max_age_ms": 1, "fields": {}}})


def test_hash_changes_with_any_shape_or_dtype_change():
    a = build_block_spec("b", [("x", "float32", (3,))], writer="w", max_age_ms=10)
    b = build_block_spec("b", [("x", "float32", (4,))], writer="w", max_age_ms=10)
    c = build_block_spec("b", [("x", "float64", (3,))], writer="w", max_age_ms=10)
    assert len({a.layout_hash, b.layout_hash, c.layout_hash}) == 3


field_st = st.tuples(
    st.sampled_from(sorted(DTYPES)),
    st.lists(st.integers(1, 40), min_size=0, max_size=3).map(tuple),
)


@settings(max_examples=200, deadline=None)
@given(st.lists(field_st, min_size=1, max_size=12), st.integers(2, 6))
def test_offsets_are_aligned_disjoint_and_sizes_add_up(fields, slots):
    decl = [(f"f{i}", dt, shape) for i, (dt, shape) in enumerate(fields)]
    spec = build_block_spec("blk", decl, writer="w", max_age_ms=1, slots=slots)
    spans = []
    for f, (_, dt, shape) in zip(spec.fields.values(), decl, strict=True):
        assert f.dtype == np.dtype(dt) and f.shape == shape
        assert f.nbytes == int(np.prod(shape, dtype=np.int64)) * np.dtype(dt).itemsize
        assert f.offset % np.dtype(dt).itemsize == 0 and f.offset % 8 == 0
        if f.nbytes >= CACHE_LINE:
            assert f.offset % CACHE_LINE == 0
        spans.append((f.offset, f.offset + f.nbytes))
    spans.sort()
    for (_, end), (start, _) in itertools.pairwise(spans):
        assert end <= start
    assert spans[-1][1] <= spec.data_size
    assert spec.slot_size % CACHE_LINE == 0 and spec.slot_size == SLOT_META_SIZE + spec.data_size
    assert spec.total_size == HEADER_SIZE + slots * spec.slot_size
    assert spec.payload_bytes == sum(f.nbytes for f in spec.fields.values())
