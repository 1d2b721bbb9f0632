"""AVSN runtime: shared-memory blocks, the layout, process roles, the supervisor (paper 3.3.3).

Public API (docs/runtime.md, "The block protocol")::

    layout = load_layout("shm_layout.yaml")
    spec = layout.blocks["r1_observation"]
    w = Block.create(spec, run_id="demo"); r = Block.attach(spec, run_id="demo")
    w.write({...}, capture_ns=t, frame_id=k, valid=True)
    snap = r.read(); snap = r.read(max_age_s=0.2)  # a Snapshot, or Empty / Stale / Torn (falsy)
    if snap.ok: use(snap.data)
    r.close(); w.close(); w.unlink()

This package imports numpy, pyyaml, msgpack and the standard library only.
"""

from .block import (
    Block,
    BlockError,
    BlockExists,
    BlockMismatch,
    BlockMissing,
    BlockWriteError,
    PollMode,
    WriterConflict,
)
from .layout import BlockSpec, FieldSpec, Layout, LayoutError, build_block_spec, load_layout
from .snapshot import Empty, ReadOutcome, SlotMeta, Snapshot, Stale, Torn

__all__ = [
    "Block",
    "BlockError",
    "BlockExists",
    "BlockMismatch",
    "BlockMissing",
    "BlockSpec",
    "BlockWriteError",
    "Empty",
    "FieldSpec",
    "Layout",
    "LayoutError",
    "PollMode",
    "ReadOutcome",
    "SlotMeta",
    "Snapshot",
    "Stale",
    "Torn",
    "WriterConflict",
    "build_block_spec",
    "load_layout",
]
