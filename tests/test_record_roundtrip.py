"""The exact channel: every dtype and shape a block may declare, and every block of the pipeline's
layout, comes back from the MCAP file with the same bytes, dtype, shape and header."""

from __future__ import annotations

import numpy as np
import pytest
from record_helpers import every_dtype_layout, random_fields
from runtime_helpers import sweep, unique_run_id

from avsn.record.blocks_io import Poller
from avsn.record.mcap_file import Recording, RecordingWriter
from avsn.runtime import Block
from avsn.runtime.block import Empty, Overwritten
from avsn.runtime.layout import load_layout


@pytest.fixture
def run_id():
    rid = unique_run_id("rec")
    yield rid
    sweep(rid)


def _record(tmp_path, layout, names, writes, run_id, compression="lz4"):
    """Write ``writes`` (list of (block, fields, frame_id, valid)) through real blocks, poll each
    write with a Poller (as the recorder does) and record it; returns what was written."""
    blocks = {n: Block.create(layout.blocks[n], run_id) for n in names}
    pollers = {n: Poller(Block.attach(layout.blocks[n], run_id)) for n in names}
    w = RecordingWriter(tmp_path / "r.mcap", {"run_id": run_id}, compression=compression)
    for n in names:
        w.add_block(layout.blocks[n])
    expected = []
    try:
        for name, fields, frame_id, valid in writes:
            blocks[name].write(fields, capture_ns=123_000 + frame_id, frame_id=frame_id, valid=valid)
            snap = pollers[name].poll()
            assert snap is not None
            w.write_exact(snap, snap.capture_ns)
            expected.append(snap)
        w.finish({})
    finally:
        for b in (*pollers.values(), *blocks.values()):
            b.close()
        for b in blocks.values():
            b.unlink()
    return expected


@pytest.mark.parametrize("compression", ["none", "lz4", "zstd"])
def test_every_dtype_and_shape_round_trips(tmp_path, run_id, compression):
    layout = every_dtype_layout()
    spec = layout.blocks["all_dtypes"]
    rng = np.random.default_rng(0)
    writes = [("all_dtypes", random_fields(spec, rng), k, k != 1) for k in range(3)]
    _record(tmp_path, layout, ["all_dtypes"], writes, run_id, compression)
    back = list(Recording(tmp_path / "r.mcap").snapshots())
    assert len(back) == 3
    for (_, fields, frame_id, valid), snap in zip(writes, back, strict=True):
        assert (snap.frame_id, snap.valid, snap.capture_ns) == (frame_id, valid, 123_000 + frame_id)
        assert snap.seq == frame_id + 1
        assert snap.publish_ns >= snap.capture_ns
        for f in spec.fields.values():
            got = snap.fields[f.name]
            assert got.dtype == f.dtype and got.shape == f.shape, f.name
            assert got.tobytes() == np.asarray(fields[f.name]).tobytes(), f.name  # bit for bit (NaNs too)


def test_every_pipeline_block_round_trips(tmp_path, run_id):
    layout = load_layout()
    names = list(layout.blocks)
    rng = np.random.default_rng(1)
    writes = [(n, random_fields(layout.blocks[n], rng), 7, True) for n in names]
    _record(tmp_path, layout, names, writes, run_id)
    back = {s.block: s for s in Recording(tmp_path / "r.mcap").snapshots()}
    assert set(back) == set(names)
    for name, fields, _, _ in writes:
        for fname, value in fields.items():
            assert back[name].fields[fname].tobytes() == value.tobytes(), (name, fname)
            assert back[name].fields[fname].dtype == value.dtype


def test_poller_counts_snapshots_it_never_saw(run_id):
    layout = every_dtype_layout()
    spec = layout.blocks["all_dtypes"]
    w = Block.create(spec, run_id)
    p = Poller(Block.attach(spec, run_id))
    try:
        fields = random_fields(spec, np.random.default_rng(2))
        w.write(fields, frame_id=-1)
        w.write(fields, frame_id=0)
        assert p.poll().frame_id == 0 and p.dropped == 0 and p.before_first == 1
        assert p.poll() is None  # nothing new
        for k in range(1, 6):
            w.write(fields, frame_id=k)
        assert p.poll().frame_id == 5
        assert p.dropped == 4 and p.seen == 2
    finally:
        p.close()
        w.close()
        w.unlink()


def test_poll_all_catches_up_on_what_the_ring_still_holds(run_id):
    layout = every_dtype_layout()
    spec = layout.blocks["all_dtypes"]  # 3 slots: the last 3 publishes stay readable
    w = Block.create(spec, run_id)
    p = Poller(Block.attach(spec, run_id))
    try:
        fields = random_fields(spec, np.random.default_rng(3))
        w.write(fields, frame_id=0)
        assert [s.frame_id for s in p.poll_all()] == [0]
        assert p.poll_all() == []
        w.write(fields, frame_id=1)
        w.write(fields, frame_id=2)
        assert [s.frame_id for s in p.poll_all()] == [1, 2] and p.dropped == 0
        for k in range(3, 8):  # five publishes; the ring keeps 5, 6, 7
            w.write(fields, frame_id=k)
        got = p.poll_all()
        assert [s.frame_id for s in got] == [5, 6, 7] and [s.seq for s in got] == [6, 7, 8]
        assert p.dropped == 2 and p.seen == 6
        assert all(got[0].fields[k].tobytes() == v.tobytes() for k, v in fields.items())
    finally:
        p.close()
        w.close()
        w.unlink()


def test_read_number_says_which_publishes_are_gone(run_id):
    spec = every_dtype_layout().blocks["all_dtypes"]
    w = Block.create(spec, run_id)
    try:
        fields = random_fields(spec, np.random.default_rng(4))
        assert isinstance(w.read_number(1), Empty)  # not yet published
        for k in range(5):
            w.write(fields, frame_id=10 + k)
        assert isinstance(w.read_number(2), Overwritten) and w.read_number(2).number == 2
        assert [w.read_number(n).frame_id for n in (3, 4, 5)] == [12, 13, 14]
        with pytest.raises(ValueError, match="publish numbers start at 1"):
            w.read_number(0)
    finally:
        w.close()
        w.unlink()
