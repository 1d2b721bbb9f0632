"""One shared-memory block: an N-slot seqlock with one writer and any number of readers.

docs/runtime.md "The block protocol". Binary form (all little-endian, offsets in bytes):

    header (256 B)  u64 words: 0 magic "AVSNBLK2", 1 version, 2 header size, 3 slots,
                    4 logical size, 5 slot size, 6-7 layout hash (16 B), 8 writer pid;
                    16 latest slot index, 17 publish count (own cache line, written per publish;
                    its low 32 bits are the futex word waiting readers sleep on);
                    24 read retries, 25 read failures (written by readers, approximate)
    slot i          meta (64 B): i64 seqlock counter, capture_ns, publish_ns, frame_id, valid,
                    publish number (1 = the block's first write)
                    then the fields at the offsets of the BlockSpec

Writer: pick slot ``(latest + 1) % N``, make its seq odd, fill meta and fields, make seq even
(``+2`` in total), then publish the index in ``latest``, bump the publish count and wake the
readers sleeping on it (:mod:`.futex`; the magic's "2" is this protocol: a writer that wakes).
Reader: load
``latest``, load that slot's seq, copy the whole slot out, load seq again; accept only if it was
even and unchanged, else retry (bounded, counted). With N slots the writer must lap N-1 other
slots before it can touch the one a reader is copying, so retries are rare unless the writer is
much faster than one copy.

Memory ordering. Every counter is an aligned 8-byte numpy store or load, which x86-64 performs as
one instruction (no tearing). x86-64 is TSO: stores become visible in program order and loads are
not reordered with other loads, and every numpy call is an opaque C call the compiler cannot move
other memory accesses across. So "seq odd -> data -> seq even -> latest" is seen in that order by
every reader, and "seq -> data -> seq" is read in that order. That is the whole assumption. On
ARM (aarch64) or POWER the hardware may reorder both, and a correct port needs a release barrier
(``dmb ish`` / ``stlr``) before the even seq store and before the ``latest`` store, and acquire
barriers (``ldar`` / ``dmb ishld``) after the first seq load and before the second; pure Python
cannot emit them, so that port needs a small C helper (or ``std::atomic`` via a compiled module).

A reader never hands out a view into shared memory: :meth:`Block.read` returns a
:class:`Snapshot` whose arrays live in private memory (one copy of the slot per read), or an
:class:`Empty` / :class:`Stale` / :class:`Torn` outcome saying why there is none (.snapshot).
"""

from __future__ import annotations

import enum
import os
import sys
import time
from typing import Any

import numpy as np

from . import futex
from .block_check import BlockWriteError, checked_fields
from .errors import BlockError, BlockExists, BlockMismatch, BlockMissing, WriterConflict
from .layout import HEADER_SIZE, SLOT_META_SIZE, BlockSpec
from .shm import open_segment, pid_alive, segment_name, unlink_segment
from .snapshot import EMPTY, Empty, Overwritten, ReadOutcome, SlotMeta, Snapshot, Stale, Torn

__all__ = [
    "Block", "BlockError", "BlockExists", "BlockMismatch", "BlockMissing", "BlockWriteError", "Empty",
    "Overwritten", "PollMode", "ReadOutcome", "SlotMeta", "Snapshot", "Stale", "Torn", "WriterConflict",
]  # fmt: skip

# "2": writers wake futex waiters; a reader of this protocol would sleep forever on a "1" writer
MAGIC = int.from_bytes(b"AVSNBLK2", "little")
_H_MAGIC, _H_VERSION, _H_HEADER, _H_SLOTS, _H_SIZE, _H_SLOT_SIZE, _H_HASH0, _H_HASH1, _H_PID = range(9)
_H_LATEST, _H_COUNT = 16, 17
_H_RETRIES, _H_FAILURES = 24, 25
_M_SEQ, _M_CAPTURE, _M_PUBLISH, _M_FRAME, _M_VALID, _M_NUMBER = range(6)
DEFAULT_MAX_RETRIES = 100


class PollMode(enum.Enum):
    """How :meth:`Block.wait_newer` waits (docs/runtime.md "Waiting" for what each costs)."""

    FUTEX = "futex"  # sleep in the kernel until the write wakes us (polls with SLEEP off Linux)
    SPIN = "spin"  # re-read the counter in a loop: lowest latency, burns a core
    YIELD = "yield"  # sched_yield between reads: a core when idle, a scheduler slice under load
    SLEEP = "sleep"  # 50 us sleeps: little CPU, adds the timer slack to the latency

    @classmethod
    def parse(cls, value: PollMode | str) -> PollMode:
        if isinstance(value, cls):
            return value
        try:
            return cls(value)
        except ValueError:
            known = ", ".join(m.value for m in cls)
            raise ValueError(f"poll must be one of {known}; got {value!r}") from None


class Block:
    """A handle on one block segment. Use :meth:`create` (owner) or :meth:`attach`.

    :meth:`read` returns a :data:`ReadOutcome`. ``retries`` and ``failures`` count this handle's
    retried copies and given-up (torn) reads.
    """

    def __init__(self, spec: BlockSpec, run_id: str, shm, owner: bool, max_retries: int):
        self.spec = spec
        self.run_id = run_id
        self.name = segment_name(run_id, spec.name)
        self.owner = owner
        self.max_retries = max_retries
        self.retries = 0
        self.failures = 0
        self._shm = shm
        self._claimed = False
        buf = shm.buf
        self._hdr = np.ndarray((32,), np.uint64, buffer=buf, offset=0)
        # the publish count's low 32 bits (little-endian: its first 4 bytes)
        self._futex_addr = self._hdr.ctypes.data + _H_COUNT * 8 + (4 if sys.byteorder == "big" else 0)
        self._metas = []
        self._slots_u8 = []
        self._fields = []  # per slot: list of (name, view)
        for i in range(spec.slots):
            base = HEADER_SIZE + i * spec.slot_size
            self._metas.append(np.ndarray((8,), np.int64, buffer=buf, offset=base))
            self._slots_u8.append(np.ndarray((spec.slot_size,), np.uint8, buffer=buf, offset=base))
            self._fields.append(
                [
                    (
                        f.name,
                        np.ndarray(f.shape, f.dtype, buffer=buf, offset=base + SLOT_META_SIZE + f.offset),
                    )
                    for f in spec.fields.values()
                ]
            )
        # one structured dtype over a whole slot: a private copy of the slot is turned into field
        # arrays by one view and one index per field (cheaper than an ndarray per field)
        fields = list(spec.fields.values())
        self._slot_dtype = np.dtype(
            {
                "names": [f.name for f in fields],
                "formats": [(f.dtype, f.shape) if f.shape else f.dtype for f in fields],
                "offsets": [SLOT_META_SIZE + f.offset for f in fields],
                "itemsize": spec.slot_size,
            }
        )
        self._names = [f.name for f in fields]
        self._wlayout = [(f.name, f.dtype, f.shape) for f in fields]

    # ------------------------------------------------------------------ lifecycle
    @classmethod
    def create(cls, spec: BlockSpec, run_id: str, max_retries: int = DEFAULT_MAX_RETRIES) -> Block:
        """Create the segment (fails if it exists) and write its header. Owner side (supervisor)."""
        name = segment_name(run_id, spec.name)
        try:
            shm = open_segment(name, create=True, size=spec.total_size)
        except FileExistsError as e:
            raise BlockExists(f"segment {name} already exists (another run with id '{run_id}'?)") from e
        block = cls(spec, run_id, shm, owner=True, max_retries=max_retries)
        hdr = block._hdr
        hdr[_H_VERSION] = spec.version
        hdr[_H_HEADER] = HEADER_SIZE
        hdr[_H_SLOTS] = spec.slots
        hdr[_H_SIZE] = spec.total_size
        hdr[_H_SLOT_SIZE] = spec.slot_size
        h = np.frombuffer(spec.layout_hash, np.uint64)
        hdr[_H_HASH0], hdr[_H_HASH1] = h[0], h[1]
        hdr[_H_LATEST] = spec.slots - 1  # the first write goes to slot 0
        hdr[_H_MAGIC] = MAGIC  # last: a half-made header never looks valid
        return block

    @classmethod
    def attach(cls, spec: BlockSpec, run_id: str, max_retries: int = DEFAULT_MAX_RETRIES) -> Block:
        """Attach an existing segment; refuses a missing one or one made from another declaration."""
        name = segment_name(run_id, spec.name)
        try:
            shm = open_segment(name, create=False)
        except FileNotFoundError as e:
            raise BlockMissing(f"no segment {name} (is the run '{run_id}' up?)") from e
        if shm.size < HEADER_SIZE:
            shm.close()
            raise BlockMismatch(
                f"{name}: segment is {shm.size} B, smaller than a header; expected {spec.total_size} B"
            )
        hdr = np.ndarray((32,), np.uint64, buffer=shm.buf, offset=0)
        found = {
            "magic": int(hdr[_H_MAGIC]),
            "version": int(hdr[_H_VERSION]),
            "hash": (
                int(hdr[_H_HASH0]).to_bytes(8, "little") + int(hdr[_H_HASH1]).to_bytes(8, "little")
            ).hex(),
            "size": int(hdr[_H_SIZE]),
        }
        del hdr
        expected = {
            "magic": MAGIC,
            "version": spec.version,
            "hash": spec.layout_hash.hex(),
            "size": spec.total_size,
        }
        for key in ("magic", "version", "hash", "size"):
            if found[key] != expected[key] or (key == "size" and shm.size < spec.total_size):
                shm.close()
                raise BlockMismatch(
                    f"{name}: {key} mismatch: segment has {found[key]!r}, "
                    f"layout '{spec.name}' expects {expected[key]!r}"
                )
        return cls(spec, run_id, shm, owner=False, max_retries=max_retries)

    def close(self) -> None:
        """Drop this process's mapping (views first, or the mmap refuses to close)."""
        if self._shm is None:
            return
        self._hdr = None
        self._metas = self._slots_u8 = self._fields = []
        self._shm.close()
        self._shm = None

    def unlink(self) -> None:
        """Remove the segment name (owner side). Existing mappings stay valid until closed."""
        unlink_segment(self.name)

    def __enter__(self) -> Block:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ header
    @property
    def publish_count(self) -> int:
        """How many writes were published so far (monotonic)."""
        return int(self._hdr[_H_COUNT])

    @property
    def writer_pid(self) -> int:
        return int(self._hdr[_H_PID])

    @property
    def shared_retries(self) -> tuple[int, int]:
        """(retries, failures) summed over every reader of this block (approximate)."""
        return int(self._hdr[_H_RETRIES]), int(self._hdr[_H_FAILURES])

    def latest_meta(self) -> SlotMeta:
        """The latest slot's number, capture_ns, frame_id and valid flag, no copy (may race)."""
        meta = self._metas[int(self._hdr[_H_LATEST])]
        return SlotMeta(
            int(meta[_M_NUMBER]), int(meta[_M_CAPTURE]), int(meta[_M_FRAME]), bool(meta[_M_VALID])
        )

    # ------------------------------------------------------------------ write
    def write(
        self,
        data: dict[str, Any] | None,
        *,
        capture_ns: int | None = None,
        frame_id: int = 0,
        valid: bool = True,
    ) -> int:
        """Publish one snapshot; returns its number. Every field is checked before memory is touched.

        ``capture_ns`` defaults to now (CLOCK_MONOTONIC); pass the upstream one to carry it through
        the pipeline. ``valid=False`` with ``data=None`` publishes "no meaningful data" (zeroed).
        """
        arrays = checked_fields(self.spec, self._wlayout, data, valid)
        if not self._claimed:
            self._claim_writer()
        hdr = self._hdr
        i = (int(hdr[_H_LATEST]) + 1) % self.spec.slots
        meta = self._metas[i]
        seq = int(meta[_M_SEQ])
        if seq & 1:  # a writer died mid-write; its slot is garbage either way
            seq += 1
        meta[_M_SEQ] = seq + 1  # odd: being written
        if arrays:
            for (_, view), arr in zip(self._fields[i], arrays, strict=True):
                view[...] = arr  # dtype and shape already checked; cheaper than np.copyto
        else:
            for _, view in self._fields[i]:
                view.fill(0)
        now = time.monotonic_ns()
        meta[_M_CAPTURE] = now if capture_ns is None else capture_ns
        meta[_M_PUBLISH] = now
        meta[_M_FRAME] = frame_id
        meta[_M_VALID] = 1 if valid else 0
        number = int(hdr[_H_COUNT]) + 1
        meta[_M_NUMBER] = number
        meta[_M_SEQ] = seq + 2  # even: complete
        hdr[_H_LATEST] = i
        hdr[_H_COUNT] = number
        if _FUTEX:
            futex.wake(self._futex_addr)  # ~1 us; the kernel returns at once when nobody sleeps
        return number

    def _claim_writer(self) -> None:
        pid = os.getpid()
        other = int(self._hdr[_H_PID])
        if other not in (0, pid) and pid_alive(other):
            raise WriterConflict(f"block '{self.spec.name}' is already written by live pid {other}")
        self._hdr[_H_PID] = pid
        self._claimed = True

    # ------------------------------------------------------------------ read
    def read(self, max_age_s: float | None = None, out: Snapshot | None = None) -> ReadOutcome:
        """Copy out the latest snapshot: a :class:`Snapshot`, or :class:`Empty` (never written),
        :class:`Stale` (older than ``max_age_s``) or :class:`Torn` (every retry overlapped a write).

        ``max_age_s``: "fresh or nothing"; a snapshot whose ``capture_ns`` is older is refused.
        ``out``: a Snapshot from an earlier read of this block whose private buffer is reused (its
        old contents are overwritten); saves the allocation on large blocks.
        """
        hdr = self._hdr
        metas = self._metas
        slots = self._slots_u8
        size = self.spec.slot_size
        if out is not None and out.buf is not None and out.buf.size == size:
            buf = out.buf
        else:
            buf = np.empty(size, np.uint8)
        for attempt in range(self.max_retries + 1):
            i = int(hdr[_H_LATEST])
            meta = metas[i]
            s1 = int(meta[_M_SEQ])
            if s1 == 0:
                return EMPTY
            if not s1 & 1:
                np.copyto(buf, slots[i])
                if int(meta[_M_SEQ]) == s1:
                    break
            if attempt < self.max_retries:
                self.retries += 1
                hdr[_H_RETRIES] += 1
        else:
            self.failures += 1
            hdr[_H_FAILURES] += 1
            return Torn(self.max_retries + 1)
        meta = buf[:48].view(np.int64).tolist()  # seq, capture, publish, frame, valid, number
        if max_age_s is not None:
            age_ns = time.monotonic_ns() - meta[_M_CAPTURE]
            if age_ns > max_age_s * 1e9:
                return Stale(age_ns * 1e-9, max_age_s, meta[_M_FRAME])
        return self._snapshot(buf, meta)

    def read_number(self, number: int) -> Snapshot | Empty | Overwritten:
        """Copy out publish ``number`` (1 = the first write) while the ring still holds it: the N
        slots keep the last N publishes, less the one being written, so a reader at most N - 1
        publishes behind misses none (the recorder catches up this way). :class:`Overwritten` once
        the writer has reused its slot, :class:`Empty` before it is published."""
        if number < 1:
            raise ValueError(f"read_number: publish numbers start at 1, got {number}")
        if number > int(self._hdr[_H_COUNT]):
            return EMPTY
        for i, meta in enumerate(self._metas):
            s1 = int(meta[_M_SEQ])
            if s1 & 1 or int(meta[_M_NUMBER]) != number:
                continue  # another publish, or this one being overwritten right now
            buf = np.empty(self.spec.slot_size, np.uint8)
            np.copyto(buf, self._slots_u8[i])
            copied = buf[:48].view(np.int64).tolist()
            if int(meta[_M_SEQ]) == s1 and copied[_M_NUMBER] == number:
                return self._snapshot(buf, copied)
            break  # the writer took the slot during the copy
        return Overwritten(number)

    def _snapshot(self, buf: np.ndarray, meta: list[int]) -> Snapshot:
        """The Snapshot of a private copy of one slot, given its meta words as read from it."""
        _, capture_ns, publish_ns, frame_id, valid, number = meta
        rec = buf.view(self._slot_dtype)  # shape (1,): [0] gives an array field or a numpy scalar
        data = {name: rec[name][0] for name in self._names}
        return Snapshot(number, capture_ns, publish_ns, frame_id, valid != 0, data, buf)

    def read_fresh(self) -> ReadOutcome:
        """:meth:`read` with the block's own ``max_age_ms`` from the layout."""
        return self.read(max_age_s=self.spec.max_age_ms * 1e-3)

    def wait_newer(self, count: int, timeout_s: float, poll: PollMode | str = PollMode.FUTEX) -> bool:
        """Wait until ``publish_count > count``; ``False`` when ``timeout_s`` passed first.

        ``poll`` (a :class:`PollMode` or its value; anything else raises ``ValueError``): the
        default sleeps in the kernel and is woken by the write, so an idle reader uses no CPU.
        """
        mode = PollMode.parse(poll)
        if mode is PollMode.FUTEX and not _FUTEX:
            mode = PollMode.SLEEP
        hdr = self._hdr
        deadline = time.monotonic() + timeout_s
        if mode is PollMode.FUTEX:
            while True:
                now_count = int(hdr[_H_COUNT])
                if now_count > count:
                    return True
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                futex.wait(self._futex_addr, now_count, left)
        n = 0
        while int(hdr[_H_COUNT]) <= count:
            n += 1
            if n & 63 == 0 and time.monotonic() > deadline:
                return False
            if mode is PollMode.YIELD:
                os.sched_yield()
            elif mode is PollMode.SLEEP:
                time.sleep(50e-6)
        return True


_FUTEX = futex.AVAILABLE
