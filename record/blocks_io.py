"""Every call of this package (and of ``avsn.web``) into the block API, in one place.

The recorder, the replay and the web view only use what is here: attach a block read-only, see
whether it has something new, copy the latest snapshot out (or every new one the block's ring
still holds: the recorder), write a snapshot (replay). When the
runtime's read API changes (an outcome type instead of ``None``), this module is the one to adapt.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from avsn.runtime.block import Block, BlockError, Snapshot, Torn
from avsn.runtime.layout import BlockSpec

__all__ = [
    "BlockError", "Captured", "Poller", "attach", "latest_frame_id", "publish_count", "read_latest",
    "write_snapshot",
]  # fmt: skip


@dataclasses.dataclass(frozen=True)
class Captured:
    """A private copy of one published snapshot, with its header."""

    block: str
    seq: int  # the block's publish number (1 = first write)
    capture_ns: int
    publish_ns: int
    frame_id: int
    valid: bool
    fields: dict[str, np.ndarray]  # arrays (scalars as 0-d arrays) in this process's memory


def attach(spec: BlockSpec, run_id: str) -> Block:
    """A read handle on a live block (``BlockMissing`` / ``BlockMismatch`` from the runtime)."""
    return Block.attach(spec, run_id)


def publish_count(block: Block) -> int:
    """How many snapshots the block's writer has published so far."""
    return block.publish_count


def latest_frame_id(block: Block) -> int | None:
    """The frame_id of the latest snapshot (header only, no copy), or None if never written."""
    return block.latest_meta().frame_id if block.publish_count else None


def _captured(name: str, snap: Snapshot) -> Captured:
    fields = {k: np.asarray(v) for k, v in snap.data.items()}
    return Captured(name, snap.seq, snap.capture_ns, snap.publish_ns, snap.frame_id, snap.valid, fields)


def read_latest(block: Block) -> Captured | None:
    """The latest snapshot, or None when the block was never written or every retry was torn."""
    snap = block.read()
    return _captured(block.spec.name, snap) if snap.ok else None


class Poller:
    """Watches one block for new snapshots; counts the ones it never saw (``dropped``).

    A reader cannot slow the writer (the seqlock never waits for readers), so a reader that falls
    behind loses snapshots: the publish numbers it skipped are counted here, never hidden.
    """

    def __init__(self, block: Block):
        self.block = block
        self.name = block.spec.name
        self.last_seq = 0
        self.seen = 0
        self.dropped = 0
        self.before_first = 0  # publishes before this poller's first snapshot (it started late)
        self.torn = 0

    def has_new(self) -> bool:
        return self.block.publish_count > self.last_seq

    def poll(self) -> Captured | None:
        """The latest snapshot if it is newer than the last one returned, else None."""
        if not self.has_new():
            return None
        snap = self.block.read()
        if isinstance(snap, Torn):  # torn on every retry: the writer lapped us; the next poll tries again
            self.torn += 1
            return None
        if not snap.ok:
            return None
        if snap.seq <= self.last_seq:
            return None
        return self._take(snap)

    def _take(self, snap: Snapshot) -> Captured:
        """Count ``snap`` as seen, and the publishes since the last one taken as missed."""
        if self.last_seq == 0:
            self.before_first = snap.seq - 1
        else:
            self.dropped += snap.seq - self.last_seq - 1
        self.last_seq = snap.seq
        self.seen += 1
        return _captured(self.name, snap)

    def poll_all(self) -> list[Captured]:
        """Every snapshot published since the last one returned that the block's ring still holds,
        in publish order (the first call: the latest only). Those the writer has already reused
        the slot of are counted in ``dropped``; with N slots none is lost while this poller runs at
        most N - 1 publishes behind."""
        if not self.has_new():
            return []
        if self.last_seq == 0:
            snap = self.poll()
            return [] if snap is None else [snap]
        snaps = (self.block.read_number(n) for n in range(self.last_seq + 1, self.block.publish_count + 1))
        # an Overwritten one had its slot reused before this poller looked: _take counts it missed
        return [self._take(snap) for snap in snaps if snap.ok]

    def close(self) -> None:
        self.block.close()


def write_snapshot(block: Block, fields: dict[str, np.ndarray], capture_ns: int, frame_id: int,
                   valid: bool) -> int:  # fmt: skip
    """Publish one snapshot as recorded (fields, header stamps and validity flag); the replay's writes."""
    return block.write(fields, capture_ns=capture_ns, frame_id=frame_id, valid=valid)
