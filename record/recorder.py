"""The recorder role: copies every new snapshot of the recorded blocks into an MCAP file.

It only reads (a seqlock reader never makes the writer wait), polls each block's publish count at
its ``rate_hz`` (default 200 Hz, far above the blocks' 10 Hz), copies new snapshots out (every one
the block's ring of slots still holds, so a poll up to two publishes late loses none) and hands
them to a writer thread that encodes the exact channel, converts the viewer channels and writes
the file, so the polling never waits on disk or on JPEG encoding. What it cannot keep is counted:
``dropped`` (publish numbers it never saw, because the writer had reused their slots before it looked)
and ``queue_dropped`` (snapshots it saw but the writer thread had no room for); publishes before
its first look at a block (it started after the block's writer) are ``before_start``. Both are logged,
repeated on ``/avsn/recorder`` every second and stored in the file's ``avsn.recording`` metadata.

Run config entry (what ``avsn-supervisor start --record PATH`` adds)::

    - name: recorder
      kind: avsn.record.recorder:RecorderRole
      rate_hz: 200
      params: {path: run.mcap, blocks: [camera_raw, ...]}   # blocks: [] = the default set
"""

from __future__ import annotations

import dataclasses
import logging
import queue
import threading
import time
from pathlib import Path

from avsn.runtime import manifest as mf
from avsn.runtime.role import Role
from avsn.runtime.wiring import Wiring

from .blocks_io import Poller, attach, read_latest
from .foxglove_msgs import viewer_messages
from .mcap_file import COMPRESSION, RecordingWriter

# every block a replay in place of sim needs, plus what the policy saw and did
DEFAULT_BLOCKS = ("camera_raw", "robot_state", "lidar_scan", "world_truth",
                  "r1_observation", "r1_action", "attention_heatmap")  # fmt: skip
_STOP = object()


# the last block of a lockstep frame: rl's answer (then the sim renders the next frame, which gives
# the recorder the render's time to copy every block of this one); else the sim's last write
LOCKSTEP_TRIGGERS = ("r1_action", "world_truth")


class RecorderError(ValueError):
    """The recorder's parameters do not fit the run."""


class RecorderRole(Role):
    @dataclasses.dataclass(frozen=True)
    class Params:
        path: str = "run.mcap"
        blocks: list[str] = dataclasses.field(default_factory=list)  # [] = DEFAULT_BLOCKS in the run
        viewer: bool = True  # also write the Foxglove viewer channels
        compression: str = "lz4"  # none | lz4 | zstd
        queue_mb: float = 256.0  # snapshot bytes waiting for the writer thread before new ones are dropped

    def __init__(self, ctx, params: Params):
        super().__init__(ctx, params)
        blocks = ctx.layout.blocks
        if params.compression not in COMPRESSION:
            raise RecorderError(f"recorder: compression must be one of {sorted(COMPRESSION)}")
        if not params.queue_mb > 0:
            raise RecorderError(f"recorder: queue_mb must be > 0, got {params.queue_mb}")
        if params.blocks:
            unknown = [b for b in params.blocks if b not in blocks]
            if unknown:
                raise RecorderError(
                    f"recorder: unknown block(s) {', '.join(unknown)} (this run has: {', '.join(blocks)})"
                )
            self.record_blocks = list(params.blocks)
        else:
            self.record_blocks = [b for b in DEFAULT_BLOCKS if b in blocks]
        trigger = next((b for b in LOCKSTEP_TRIGGERS if b in self.record_blocks), None)
        if ctx.clock == "lockstep" and trigger is not None:
            # lockstep runs as fast as its stages: a fixed poll rate can fall behind a fast frame
            # loop, so step once per frame, woken by the frame's last write (the futex), and read
            # every block then; the recorder still never holds a writer back
            self.wiring = Wiring(inputs=[trigger], trigger=trigger)
        self.pollers: list[Poller] = []
        self.queue_dropped = 0
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._queued_bytes = 0  # approximate (updated by both threads without a lock: a budget, not a count)
        self._budget_bytes = int(params.queue_mb * 1e6)
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None

    def setup(self) -> None:
        layout = self.ctx.layout
        m = mf.read_manifest(self.ctx.run_id)
        # CLOCK_MONOTONIC stamps -> wall-clock log times (Foxglove shows dates), fixed once
        self.wall_offset_ns = time.time_ns() - time.monotonic_ns()
        info = {
            "run_id": self.ctx.run_id,
            "clock": self.ctx.clock,
            "started_utc": m.get("started_utc"),
            "config": m["config"],
            "layout": m["layout"],
            "wall_offset_ns": self.wall_offset_ns,
            "blocks": self.record_blocks,
        }
        self.path = self._path_for_restart(m)
        self.writer = RecordingWriter(self.path, info, compression=self.params.compression)
        for name in self.record_blocks:
            self.writer.add_block(layout.blocks[name])
            self.pollers.append(Poller(attach(layout.blocks[name], self.ctx.run_id)))
        self._thread = threading.Thread(target=self._write_loop, name="recorder-writer", daemon=True)
        self._thread.start()
        self.log.info("recording %s to %s", ", ".join(self.record_blocks), self.path)

    def _path_for_restart(self, m: dict) -> str:
        """The file to write: ``path``, or ``<stem>.partN<suffix>`` after N restarts of this role (the
        predecessor's file, cut short when it died, stays readable and is never overwritten)."""
        control = attach(self.ctx.layout.blocks["control"], self.ctx.run_id)
        try:
            snap = read_latest(control)
        finally:
            control.close()
        restarts = 0 if snap is None else int(snap.fields["role_restarts"][self.ctx.index])
        if restarts == 0:
            return self.params.path
        p = Path(self.params.path)
        return str(p.with_name(f"{p.stem}.part{restarts}{p.suffix}"))

    def step(self, inputs) -> None:
        if self._error is not None:
            raise RuntimeError(f"recorder: the writer thread failed: {self._error!r}") from self._error
        for p in self.pollers:
            for snap in p.poll_all():
                size = sum(a.nbytes for a in snap.fields.values())
                if self._queued_bytes + size > self._budget_bytes:
                    self.queue_dropped += 1  # the writer thread is this far behind: drop, and say so
                    continue
                self._queued_bytes += size
                self._queue.put(snap)

    def counts(self) -> dict:
        return {
            "written": dict(self.writer.written),
            "dropped": {p.name: p.dropped for p in self.pollers},
            "before_start": {p.name: p.before_first for p in self.pollers},
            "queue_dropped": self.queue_dropped,
        }

    def _write_loop(self) -> None:
        next_status = time.monotonic() + 1.0
        try:
            while True:
                try:
                    item = self._queue.get(timeout=0.2)
                except queue.Empty:
                    item = None
                if item is _STOP:
                    return
                now = time.monotonic()
                if item is not None:
                    self._queued_bytes -= sum(a.nbytes for a in item.fields.values())
                    log_ns = item.capture_ns + self.wall_offset_ns
                    self.writer.write_exact(item, log_ns)
                    if self.params.viewer:
                        for topic, msg in viewer_messages(item, log_ns):
                            self.writer.write_viewer(topic, msg, log_ns)
                if now >= next_status:
                    self.writer.write_status(self.counts(), time.time_ns())
                    next_status = now + 1.0
        except BaseException as e:  # surfaced by the next step: the role fails and is restarted
            self._error = e
            logging.getLogger(__name__).exception("recorder writer thread failed")

    def teardown(self) -> None:
        if self._thread is None:
            return
        if self._error is None:
            self.step({})  # what was published since the last poll
        self._queue.put(_STOP)
        # the backlog is written out first; the supervisor's stop timeout bounds the wait
        self._thread.join(timeout=max(1.0, self.ctx.config.stop_timeout_s - 1.0))
        if self._thread.is_alive():
            self.log.warning("writer thread still busy at stop: %s keeps its complete chunks, no summary",
                             self.path)  # fmt: skip
            return
        counts = self.counts()
        self.writer.finish(counts)
        lost = sum(counts["dropped"].values()) + counts["queue_dropped"]
        (self.log.warning if lost else self.log.info)(
            "recording %s closed: written %s, dropped %s, queue dropped %d, before start %s",
            self.path, counts["written"], counts["dropped"], counts["queue_dropped"], counts["before_start"],
        )  # fmt: skip
        for p in self.pollers:
            p.close()
