"""What a block read gives back: a :class:`Snapshot`, or why there is none (:class:`Empty`,
:class:`Stale`, :class:`Torn`; :class:`Overwritten` for a read by publish number), and the slot
metadata tuple.

``Block.read()`` returns a :data:`ReadOutcome`. Every outcome has ``ok`` (``True`` only for a
snapshot) and truthiness that follows it, so a script can write ``if snap := r.read(): ...``
and a role can tell a stale input from one never written::

    match r.read(max_age_s=0.2):
        case Snapshot() as snap: use(snap.data)
        case Stale(age_s=age): log.warning("input %.0f ms old", age * 1e3)
        case Empty() | Torn(): pass
"""

from __future__ import annotations

import dataclasses
import time
from typing import ClassVar, NamedTuple

import numpy as np


class SlotMeta(NamedTuple):
    """The latest slot's header fields, read without copying the slot (may race a write)."""

    number: int  # publish number, 1 = the block's first write
    capture_ns: int
    frame_id: int
    valid: bool


@dataclasses.dataclass
class Snapshot:
    """A private copy of one published slot. ``seq`` is the write's publish number (1, 2, ...).

    ``data`` maps field name -> ndarray for array fields and a numpy scalar (``np.int32`` ...) for
    scalar fields (shape ``[]``), all in this process's own memory (``buf``, reusable with
    ``read(out=snapshot)``).
    """

    seq: int
    capture_ns: int
    publish_ns: int
    frame_id: int
    valid: bool
    data: dict[str, np.ndarray]
    buf: np.ndarray | None = dataclasses.field(default=None, repr=False, compare=False)
    ok: ClassVar[bool] = True

    def age_s(self, now_ns: int | None = None) -> float:
        """Seconds since ``capture_ns`` (CLOCK_MONOTONIC, comparable across processes)."""
        return ((time.monotonic_ns() if now_ns is None else now_ns) - self.capture_ns) * 1e-9

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]


class ReadMiss:
    """Base of the outcomes without a snapshot: falsy, ``ok`` is ``False``."""

    ok: ClassVar[bool] = False
    reason: ClassVar[str] = ""

    def __bool__(self) -> bool:
        return False


@dataclasses.dataclass(frozen=True)
class Empty(ReadMiss):
    """The block was never written."""

    reason: ClassVar[str] = "empty"


@dataclasses.dataclass(frozen=True)
class Stale(ReadMiss):
    """The latest snapshot is older than the reader asked for."""

    age_s: float
    max_age_s: float
    frame_id: int
    reason: ClassVar[str] = "stale"


@dataclasses.dataclass(frozen=True)
class Torn(ReadMiss):
    """Every retry of the copy overlapped a write (the writer is much faster than one copy)."""

    attempts: int
    reason: ClassVar[str] = "torn"


@dataclasses.dataclass(frozen=True)
class Overwritten(ReadMiss):
    """The publish asked for by number is no longer in the block's ring (the writer reused its slot)."""

    number: int
    reason: ClassVar[str] = "overwritten"


ReadOutcome = Snapshot | Empty | Stale | Torn
EMPTY = Empty()
