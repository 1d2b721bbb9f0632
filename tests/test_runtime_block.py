"""The block protocol: round trips, refusals, freshness, validity, no leaks."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest
from runtime_helpers import sweep, unique_run_id

from avsn.runtime import (
    Block,
    BlockExists,
    BlockMismatch,
    BlockMissing,
    BlockWriteError,
    Empty,
    PollMode,
    SlotMeta,
    Snapshot,
    Stale,
    Torn,
    build_block_spec,
    load_layout,
)
from avsn.runtime.layout import DTYPES
from avsn.runtime.shm import list_segments


@pytest.fixture
def run_id():
    rid = unique_run_id("blk")
    yield rid
    sweep(rid)


def _value(dtype: np.dtype, shape, rng):
    if dtype.kind == "b":
        return rng.random(shape) > 0.5
    if dtype.kind in "iu":
        info = np.iinfo(dtype)
        return rng.integers(info.min, info.max, size=shape, dtype=dtype, endpoint=True)
    return rng.standard_normal(shape).astype(dtype)


@pytest.mark.parametrize("dtype", sorted(DTYPES))
@pytest.mark.parametrize("shape", [(), (1,), (7,), (3, 5), (2, 3, 4)])
def test_every_dtype_and_shape_round_trips(run_id, dtype, shape):
    spec = build_block_spec("rt", [("x", dtype, shape), ("tail", "uint8", (3,))], writer="w", max_age_ms=100)
    rng = np.random.default_rng(0)
    with Block.create(spec, run_id) as w, Block.attach(spec, run_id) as r:
        for k in range(5):  # more writes than slots: every slot is used and reused
            x = np.asarray(_value(np.dtype(dtype), shape, rng))
            tail = np.array([k, 2 * k, 255], np.uint8)
            w.write({"x": x, "tail": tail}, capture_ns=1000 + k, frame_id=k)
            snap = r.read()
            assert snap.frame_id == k and snap.capture_ns == 1000 + k and snap.valid and snap.seq == k + 1
            assert snap.data["x"].dtype == np.dtype(dtype) and snap.data["x"].shape == shape
            np.testing.assert_array_equal(snap.data["x"], x)
            np.testing.assert_array_equal(snap.data["tail"], tail)
        w.unlink()


def test_pipeline_blocks_round_trip(run_id):
    layout = load_layout()
    rng = np.random.default_rng(1)
    for spec in layout.blocks.values():
        data = {f.name: np.asarray(_value(f.dtype, f.shape, rng)) for f in spec.fields.values()}
        with Block.create(spec, run_id) as w, Block.attach(spec, run_id) as r:
            w.write(data, frame_id=3)
            snap = r.read()
            for name, arr in data.items():
                np.testing.assert_array_equal(snap.data[name], arr)
            w.unlink()


def test_read_returns_copies_not_views(run_id):
    spec = build_block_spec("cp", [("x", "int32", (4,))], writer="w", max_age_ms=100)
    with Block.create(spec, run_id) as w, Block.attach(spec, run_id) as r:
        w.write({"x": np.arange(4, dtype=np.int32)})
        snap = r.read()
        for _ in range(spec.slots * 2):
            w.write({"x": np.full(4, 9, np.int32)})
        np.testing.assert_array_equal(snap.data["x"], np.arange(4))
        snap.data["x"][:] = -1  # writable private memory, does not touch the block
        np.testing.assert_array_equal(r.read().data["x"], np.full(4, 9))
        w.unlink()


def test_bad_writes_raise_and_leave_the_block_unchanged(run_id):
    spec = build_block_spec("bw", [("a", "float32", (2,)), ("b", "int32", ())], writer="w", max_age_ms=100)
    with Block.create(spec, run_id) as w, Block.attach(spec, run_id) as r:
        w.write({"a": np.array([1, 2], np.float32), "b": np.int32(7)}, frame_id=1)
        before = r.read()
        count = w.publish_count
        bad = [
            {"a": np.array([1, 2], np.float32)},  # missing b
            {"a": np.array([1, 2], np.float64), "b": np.int32(0)},  # wrong dtype
            {"a": np.array([1, 2, 3], np.float32), "b": np.int32(0)},  # wrong shape
            {"a": np.array([1, 2], np.float32), "b": np.int32(0), "c": 1},  # unknown field
            {"a": np.array([1, 2], np.float32), "b": 2**40},  # does not fit int32
            {"a": np.array([1, 2], np.float32), "b": 1.5},  # float into int
        ]
        for data in bad:
            with pytest.raises(BlockWriteError):
                w.write(data, frame_id=99)
        after = r.read()
        assert w.publish_count == count
        assert after.seq == before.seq and after.frame_id == 1
        np.testing.assert_array_equal(after.data["a"], [1, 2])
        assert int(after.data["b"]) == 7
        w.write({"a": [3, 4], "b": 5})  # plain Python values that fit are accepted
        assert int(r.read().data["b"]) == 5
        w.unlink()


def test_attach_refuses_missing_and_mismatched(run_id):
    spec = build_block_spec("mm", [("x", "float32", (3,))], writer="w", max_age_ms=100)
    other = build_block_spec("mm", [("x", "float32", (4,))], writer="w", max_age_ms=100)
    with pytest.raises(BlockMissing, match=f"avsn.{run_id}.mm"):
        Block.attach(spec, run_id)
    with Block.create(spec, run_id) as w:
        with pytest.raises(BlockMismatch) as info:
            Block.attach(other, run_id)
        msg = str(info.value)
        assert "hash mismatch" in msg and spec.layout_hash.hex() in msg and other.layout_hash.hex() in msg
        w._hdr[1] = 99  # a segment written by another layout version
        with pytest.raises(BlockMismatch, match="version mismatch: segment has 99"):
            Block.attach(spec, run_id)
        w._hdr[1] = spec.version
        w._hdr[0] = 0  # not a block at all (or a half-made header)
        with pytest.raises(BlockMismatch, match="magic mismatch"):
            Block.attach(spec, run_id)
        w.unlink()


def test_staleness_and_validity_are_reported(run_id):
    spec = build_block_spec("st", [("x", "int64", ())], writer="w", max_age_ms=50)
    with Block.create(spec, run_id) as w, Block.attach(spec, run_id) as r:
        for outcome in (r.read(), r.read(max_age_s=1.0)):
            assert isinstance(outcome, Empty) and not outcome and not outcome.ok
        old = time.monotonic_ns() - 2_000_000_000
        w.write({"x": 1}, capture_ns=old, frame_id=4)
        snap = r.read()
        assert isinstance(snap, Snapshot) and snap and snap.ok
        stale = r.read(max_age_s=1.0)
        assert isinstance(stale, Stale) and not stale and stale.frame_id == 4
        assert 1.9 < stale.age_s < 10 and stale.max_age_s == 1.0
        assert isinstance(r.read_fresh(), Stale) and r.read_fresh().max_age_s == 0.05
        w.write({"x": 2})
        snap = r.read_fresh()
        assert snap.ok and snap.valid and 0 <= snap.age_s() < 1.0
        w.write(None, valid=False)
        snap = r.read_fresh()
        assert snap.ok and not snap.valid and int(snap.data["x"]) == 0
        with pytest.raises(BlockWriteError):
            w.write(None, valid=True)
        w.unlink()


def test_read_into_reuses_the_private_buffer(run_id):
    spec = build_block_spec("ri", [("x", "uint8", (1000,))], writer="w", max_age_ms=100)
    with Block.create(spec, run_id) as w, Block.attach(spec, run_id) as r:
        w.write({"x": np.full(1000, 1, np.uint8)})
        first = r.read()
        w.write({"x": np.full(1000, 2, np.uint8)})
        second = r.read(out=first)
        assert second.data["x"][0] == 2 and first.buf is second.buf
        assert first.data["x"][0] == 2  # the reused buffer: the old snapshot's arrays changed too
        w.unlink()


def test_a_read_overlapping_every_write_is_torn(run_id):
    spec = build_block_spec("tr", [("x", "int64", ())], writer="w", max_age_ms=100)
    with Block.create(spec, run_id, max_retries=3) as w, Block.attach(spec, run_id, max_retries=3) as r:
        w.write({"x": 1})
        latest = int(w._hdr[16])
        w._metas[latest][0] += 1  # the seqlock odd: as if the writer were mid-write forever
        outcome = r.read()
        assert isinstance(outcome, Torn) and outcome.attempts == 4 and not outcome
        assert r.failures == 1 and r.retries == 3 and r.shared_retries == (3, 1)
        w.unlink()


def test_latest_meta_is_a_named_tuple(run_id):
    spec = build_block_spec("lm", [("x", "int64", ())], writer="w", max_age_ms=100)
    with Block.create(spec, run_id) as w:
        w.write({"x": 1}, capture_ns=123, frame_id=9, valid=False)
        meta = w.latest_meta()
        assert isinstance(meta, SlotMeta)
        assert meta == SlotMeta(number=1, capture_ns=123, frame_id=9, valid=False)
        w.unlink()


def test_creating_an_existing_segment_raises_block_exists(run_id):
    spec = build_block_spec("ex", [("x", "int64", ())], writer="w", max_age_ms=100)
    with Block.create(spec, run_id) as w:
        with pytest.raises(BlockExists, match=f"avsn.{run_id}.ex already exists"):
            Block.create(spec, run_id)
        w.unlink()


def test_a_misspelled_poll_mode_is_refused(run_id):
    spec = build_block_spec("pm", [("x", "int64", ())], writer="w", max_age_ms=100)
    with Block.create(spec, run_id) as w:
        with pytest.raises(ValueError, match="poll must be one of futex, spin, yield, sleep; got 'yeild'"):
            w.wait_newer(0, timeout_s=0.01, poll="yeild")
        for mode in [*PollMode, "spin", "sleep"]:
            assert not w.wait_newer(0, timeout_s=0.01, poll=mode)
        w.write({"x": 1})
        assert all(w.wait_newer(0, timeout_s=0.01, poll=m) for m in PollMode)
        w.unlink()


def test_wait_newer_sees_a_write_from_another_process(run_id):
    spec = build_block_spec("wn", [("x", "int64", ())], writer="w", max_age_ms=100)
    with Block.create(spec, run_id) as w:
        code = (
            "import sys; from avsn.runtime import Block, build_block_spec\n"
            "s = build_block_spec('wn', [('x', 'int64', ())], writer='w', max_age_ms=100)\n"
            f"b = Block.attach(s, {run_id!r}); b.write({{'x': 42}}, frame_id=7); b.close()\n"
        )
        assert not w.wait_newer(0, timeout_s=0.05)
        subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
        assert w.wait_newer(0, timeout_s=5)
        snap = w.read()
        assert int(snap.data["x"]) == 42 and snap.frame_id == 7
        w.unlink()


def test_a_futex_waiter_is_woken_by_the_write_of_another_process(run_id):
    # the reader sleeps in the kernel (no polling) and must come back before its 30 s timeout
    spec = build_block_spec("fx", [("x", "int64", ())], writer="w", max_age_ms=100)
    with Block.create(spec, run_id) as w:
        code = (
            "import time; from avsn.runtime import Block, build_block_spec\n"
            "s = build_block_spec('fx', [('x', 'int64', ())], writer='w', max_age_ms=100)\n"
            f"b = Block.attach(s, {run_id!r}); time.sleep(0.3); b.write({{'x': 5}}); b.close()\n"
        )
        child = subprocess.Popen([sys.executable, "-c", code])
        try:
            t0 = time.monotonic()
            assert w.wait_newer(0, timeout_s=30, poll=PollMode.FUTEX)
            assert time.monotonic() - t0 < 25  # woken by the write, not by the timeout
            assert int(w.read().data["x"]) == 5
        finally:
            child.wait(timeout=30)
        w.unlink()


def test_clean_lifecycle_leaves_nothing_and_prints_no_leak_warning(run_id):
    code = f"""
import numpy as np
from avsn.runtime import Block, load_layout
layout = load_layout()
blocks = [Block.create(s, {run_id!r}) for s in layout.blocks.values()]
readers = [Block.attach(s, {run_id!r}) for s in layout.blocks.values()]
spec = layout.blocks["lidar_scan"]
blocks[list(layout.blocks).index("lidar_scan")].write({{"ranges_m": np.ones(306, np.float32)}})
print(readers[list(layout.blocks).index("lidar_scan")].read().data["ranges_m"].sum())
for b in readers + blocks:
    b.close()
for b in blocks:
    b.unlink()
"""
    res = subprocess.run(
        [sys.executable, "-W", "always", "-c", code], capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "306.0"
    assert "leaked" not in res.stderr and "resource_tracker" not in res.stderr, res.stderr
    assert list_segments(run_id) == []


def test_a_second_live_writer_is_refused(run_id):
    import os

    from avsn.runtime import WriterConflict

    spec = build_block_spec("wc", [("x", "int64", ())], writer="w", max_age_ms=100)
    with Block.create(spec, run_id) as owner, Block.attach(spec, run_id) as other:
        owner._hdr[8] = os.getppid()  # as if a live process (our parent) had written it
        with pytest.raises(WriterConflict, match=str(os.getppid())):
            other.write({"x": 1})
        owner._hdr[8] = 2**22 + 12345  # a pid that is not alive: a restarted writer takes over
        other.write({"x": 2})
        assert other.writer_pid == os.getpid()
        owner.unlink()
