"""The replay role: publishes a recording's snapshots in place of the role that wrote them.

An instance is named after the role it replaces (``sim``, or ``frame_acquisition``), so the layout
lets it write that role's blocks; the rest of the pipeline runs live on what it publishes, with
the recorded headers (``capture_ns`` re-based to now, ``frame_id`` and ``valid`` as recorded) and
the recorded field bytes.

* In place of ``sim`` (a source): every recorded frame (the snapshots of the sim's blocks that
  share one ``frame_id``) is published as a group. ``realtime``: at the recorded pace (the
  recorded ``capture_ns`` offsets from the first frame). ``lockstep``: as the clock owner, frame
  k+1 only after ``r1_action`` answers frame k, exactly as the sim would, so the pipeline sees
  the same inputs in the same order and a lockstep recording replays byte for byte.
* In place of ``frame_acquisition``: triggered by each ``robot_state`` the sim replay publishes,
  it publishes the recorded ``fisheye_frame`` with the same ``frame_id``.

When the recording is exhausted the role publishes nothing more and says so in its log;
``avsn-replay`` stops the run once the last frame has been answered.
"""

from __future__ import annotations

import dataclasses
import queue
import threading
import time
from collections.abc import Iterator

from avsn.runtime import manifest as mf
from avsn.runtime.layout import layout_from_dict
from avsn.runtime.role import Role
from avsn.runtime.states import RoleState
from avsn.runtime.wiring import Wiring

from .blocks_io import Captured, attach, read_latest, write_snapshot
from .mcap_file import Recording

ANSWER_BLOCK = "r1_action"
TRIGGER_BLOCK = "robot_state"  # the frame_acquisition replay follows the sim replay's frames
_END = object()


class ReplayError(ValueError):
    """A replay's parameters or recording do not fit the run."""


def frame_groups(snaps: Iterator[Captured]) -> Iterator[list[Captured]]:
    """Consecutive snapshots with the same frame_id, as lists (one sim frame each)."""
    group: list[Captured] = []
    for s in snaps:
        if group and s.frame_id != group[0].frame_id:
            yield group
            group = []
        group.append(s)
    if group:
        yield group


class ReplayRole(Role):
    @dataclasses.dataclass(frozen=True)
    class Params:
        path: str = "run.mcap"
        from_s: float = 0.0  # seconds after the recording's first frame
        to_s: float | None = None  # None: to the end
        prefetch: int = 8  # frames decoded ahead by the reader thread

    def __init__(self, ctx, params: Params):
        super().__init__(ctx, params)
        name = ctx.config.name
        self.replayed = [
            b for b, s in ctx.layout.blocks.items() if s.writer == name and b != f"status_{name}"
        ]
        if not self.replayed:
            raise ReplayError(f"replay role '{name}': the layout has no block written by '{name}'")
        if params.from_s < 0 or (params.to_s is not None and params.to_s <= params.from_s):
            raise ReplayError(f"replay: need 0 <= from_s < to_s, got {params.from_s}, {params.to_s}")
        self.source = TRIGGER_BLOCK in self.replayed  # else frame_acquisition: it follows robot_state
        if self.source:
            if ANSWER_BLOCK in ctx.layout.blocks:  # the sim's part: the lockstep clock owner
                self.wiring = Wiring(inputs=[ANSWER_BLOCK], outputs=self.replayed, answer=ANSWER_BLOCK)
            elif ctx.clock == "lockstep":
                raise ReplayError("replay: the lockstep clock needs an r1_action writer (an rl role)")
            else:
                self.wiring = Wiring(outputs=self.replayed)
        else:
            self.wiring = Wiring(
                inputs=[TRIGGER_BLOCK], outputs=self.replayed, required=[TRIGGER_BLOCK], trigger=TRIGGER_BLOCK
            )
        self.frames_published = 0
        self._queue: queue.Queue = queue.Queue(maxsize=max(1, params.prefetch))
        self._pending: list[Captured] | None = None
        self._done = False

    def setup(self) -> None:
        rec = Recording(self.params.path)
        info = rec.run_info()
        recorded = set(info["blocks"])
        missing = [b for b in self.replayed if b not in recorded]
        if missing:
            raise ReplayError(
                f"replay: {self.params.path} has no exact channel for {', '.join(missing)} "
                f"(record it with --record-blocks)"
            )
        recorded_layout = layout_from_dict(info["layout"], source=f"{self.params.path} (avsn.run)")
        for b in self.replayed:  # the recorded declaration must be the one this run uses
            if recorded_layout.blocks[b].layout_hash != self.ctx.layout.blocks[b].layout_hash:
                raise ReplayError(
                    f"replay: block '{b}' in {self.params.path} was recorded with another declaration "
                    "than this run's layout"
                )
        self.first = self._first_capture_ns(rec)
        start = self.first + int(self.params.from_s * 1e9)
        end = None if self.params.to_s is None else self.first + int(self.params.to_s * 1e9)
        offset = info["wall_offset_ns"]
        snaps = rec.snapshots(self.replayed, start + offset, None if end is None else end + offset)
        self._thread = threading.Thread(target=self._read_ahead, args=(frame_groups(snaps),), daemon=True)
        self._thread.start()
        self._peek()
        if self._pending is None:
            raise ReplayError(f"replay: {self.params.path} has no frame in the chosen range")
        if self.source:
            # the loop's frame counter is the frame the answer must carry: start at the recording's
            self.frame_id = self._pending[0].frame_id
        if self.source:
            self._wait_run_up()
        self.t0_ns = time.monotonic_ns()
        self.rec_t0_ns = self._pending[0].capture_ns
        self.log.info("replaying %s from frame %d", self.params.path, self._pending[0].frame_id)

    def _wait_run_up(self) -> None:
        """Block until every other role of the run has finished its setup (state running or waiting),
        so that no role, the recorder included, misses the first frames. Bounded by the startup
        timeout; a role that never comes up is the supervisor's business."""
        m = mf.read_manifest(self.ctx.run_id)
        others = [r["name"] for r in m["roles"] if r["name"] != self.ctx.config.name and not r["external"]]
        handles = {n: attach(self.ctx.layout.blocks[f"status_{n}"], self.ctx.run_id) for n in others}
        deadline = time.monotonic() + max(1.0, self.ctx.config.startup_timeout_s - 5.0)
        try:
            while handles and time.monotonic() < deadline:
                for n, h in list(handles.items()):
                    snap = read_latest(h)
                    if snap is not None and int(snap.fields["state"]) in (
                        RoleState.RUNNING,
                        RoleState.WAITING,
                    ):
                        handles.pop(n).close()
                time.sleep(0.05)
            if handles:
                self.log.warning("starting although %s did not come up", ", ".join(handles))
        finally:
            for h in handles.values():
                h.close()

    def _first_capture_ns(self, rec: Recording) -> int:
        for s in rec.snapshots(self.replayed):
            return s.capture_ns
        raise ReplayError(f"replay: {self.params.path} has no snapshot of {', '.join(self.replayed)}")

    def _read_ahead(self, groups) -> None:
        try:
            for g in groups:
                self._queue.put(g)
        finally:
            self._queue.put(_END)

    def _peek(self) -> list[Captured] | None:
        if self._pending is None and not self._done:
            item = self._queue.get()
            if item is _END:
                self._done = True
                self.log.info("recording exhausted after %d frames", self.frames_published)
            else:
                self._pending = item
        return self._pending

    def _publish(self, group: list[Captured]) -> None:
        now = time.monotonic_ns()
        for s in group:
            capture = self.t0_ns + (s.capture_ns - self.rec_t0_ns)
            write_snapshot(self.writers[s.block], s.fields, capture_ns=min(capture, now),
                           frame_id=s.frame_id, valid=s.valid)  # fmt: skip
        self.frames_published += 1
        self._pending = None

    def step(self, inputs) -> None:
        if self.source:
            self._step_source()
        else:
            self._step_follow(inputs[TRIGGER_BLOCK].frame_id)

    def _step_source(self) -> None:
        group = self._peek()
        if group is None:
            return
        if self.ctx.clock == "lockstep":
            self._publish(group)
            self.frame_id = group[0].frame_id  # the answer the loop waits for
            return
        due = self.t0_ns + (group[0].capture_ns - self.rec_t0_ns)
        if time.monotonic_ns() >= due:
            self._publish(group)

    def _step_follow(self, frame_id: int) -> None:
        while True:
            group = self._peek()
            if group is None or group[0].frame_id > frame_id:
                return  # not recorded (or not yet): publish nothing for this frame
            if group[0].frame_id == frame_id:
                self._publish(group)
                return
            self._pending = None  # older than the live frame: skip
