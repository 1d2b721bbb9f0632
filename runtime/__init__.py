"""AVSN runtime: shared-memory blocks, the layout, process roles, the supervisor (paper 3.3.3).

Public API (docs/runtime.md, "The block protocol")::

    layout = load_layout("shm_layout.yaml")
    spec = layout.blocks["r1_observation"]
    w = Block.create(spec, run_id="demo"); r = Block.attach(spec, run_id="demo")
    w.write({...}, capture_ns=t, frame_id=k, valid=True)
    snap = r.read(); snap = r.read(max_age_s=0.2)
    r.close(); w.close(); w.unlink()

This package imports numpy, pyyaml, msgpack and the standard library only.
"""

from .block import (
    Block,
    BlockError,
    BlockMismatch,
    BlockMissing,
    BlockWriteError,
    Snapshot,
    WriterConflict,
)
from .layout import BlockSpec, FieldSpec, Layout, LayoutError, build_block_spec, load_layout

__all__ = [
    "Block",
    "BlockError",
    "BlockMismatch",
    "BlockMissing",
    "BlockSpec",
    "BlockWriteError",
    "FieldSpec",
    "Layout",
    "LayoutError",
    "Snapshot",
    "WriterConflict",
    "build_block_spec",
    "load_layout",
]
