"""The process role: a class with setup / step / teardown, and the one loop that runs it.

docs/runtime.md "Roles" and "Clocks". A role declares the blocks it reads
(``inputs``, with the ``required`` ones), the blocks it writes (``outputs``) and how it is driven:

* rate-driven (``trigger is None``): a source, stepped at ``rate_hz`` on an absolute schedule;
* triggered (``trigger = "<input block>"``): stepped once per new item of that input, and, in
  realtime, also when none came for the trigger's ``max_age_ms`` (the step then finds the input
  stale and ``on_unusable_inputs`` runs: this is how rl stops the robot when perception stalls).

Clocks. ``realtime``: every role at its own pace, latest-value semantics, inputs checked against
their ``max_age_ms``. ``lockstep``: a triggered role waits for the trigger's next frame and then
for every other input to carry the same ``frame_id``; the clock owner (``clock_owner = True``, a
source with an ``answer`` block) emits frame k+1 only after ``answer`` carries frame_id k, so the
whole pipeline advances one frame at a time, as fast as it can compute (no wall-clock freshness).
Inputs in ``latest_inputs`` (feedback from downstream, e.g. fusion reading ``r1_action``) are
read as the latest value and never waited for.

The loop writes the role's status block (state, pid, heartbeat, counters, loop rate, step time
p50/p99) at least every ``heartbeat_s``, stops when the control block asks (run-wide or this
role's bit), on SIGTERM/SIGINT, or when its supervisor is gone.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
import signal
import time
from typing import Any

import numpy as np

from .block import Block, Snapshot
from .layout import Layout
from .run_config import RoleConfig
from .shm import pid_alive

# status block "state"
INIT, SETUP, RUNNING, WAITING, STOPPING, STOPPED, FAILED = range(7)
STATE_NAMES = ["init", "setup", "running", "waiting", "stopping", "stopped", "failed"]


@dataclasses.dataclass(frozen=True)
class NoParams:
    pass


@dataclasses.dataclass
class RoleContext:
    """What a role instance gets to know about its run."""

    run_id: str
    config: RoleConfig
    index: int  # position in the run's role list (bit in control.stop_mask)
    layout: Layout
    clock: str  # "realtime" | "lockstep"
    log: logging.Logger


class StopRequested(Exception):
    """Raised inside waits when the role has been asked to stop."""


class Role:
    """Base class of every process role. Subclasses set the block names in ``__init__``.

    Override ``setup()`` (load models, open files: anything slow belongs here, not in the module
    import), ``step(inputs)`` and ``teardown()``. ``inputs`` maps each input block name to a
    :class:`Snapshot` or ``None`` (stale, never written, or torn); a step runs only when every
    ``required`` input is present and valid, otherwise ``on_unusable_inputs`` runs (default: skip
    and count). Write outputs with :meth:`write`. Sources use ``self.frame_id`` (the loop's frame
    counter) as the frame_id of what they emit.
    """

    Params: type = NoParams

    def __init__(self, ctx: RoleContext, params: Any):
        self.ctx = ctx
        self.params = params
        self.log = ctx.log
        self.inputs: list[str] = []
        self.required: set[str] = set()
        self.outputs: list[str] = []
        self.trigger: str | None = None
        # inputs fed back from downstream (fusion reading r1_action for the next window): read as
        # the latest value, never waited for in lockstep (waiting would deadlock the loop)
        self.latest_inputs: set[str] = set()
        self.clock_owner = False
        self.answer: str | None = None  # lockstep: the block whose frame_id answers our frame
        self.frame_id = 0
        self.readers: dict[str, Block] = {}
        self.writers: dict[str, Block] = {}

    # -- to override
    def setup(self) -> None:
        pass

    def step(self, inputs: dict[str, Snapshot | None]) -> None:
        raise NotImplementedError

    def teardown(self) -> None:
        pass

    def on_unusable_inputs(self, inputs: dict[str, Snapshot | None], missing: list[str]) -> None:
        """Called instead of step when a required input is stale/missing/invalid (rl: stop the robot)."""

    # -- helpers
    def write(self, block: str, data: dict | None, **kwargs) -> int:
        return self.writers[block].write(data, **kwargs)


class RoleLoop:
    """Runs one role instance in this process until it is asked to stop."""

    def __init__(self, role: Role, supervisor_pid: int | None = None, is_parent: bool = True):
        self.role = role
        self.is_parent = is_parent
        self.ctx = role.ctx
        self.supervisor_pid = supervisor_pid
        cfg = self.ctx.config
        self.period_s = 1.0 / cfg.rate_hz
        self.heartbeat_s = cfg.heartbeat_s
        self._signal_stop = False
        self._durations = np.zeros(256, np.float64)
        self._n = 0
        self._steps_at_beat = 0
        self._last_beat = 0.0
        self._last_control = 0.0
        self.counters = dict(steps=0, stale_inputs=0, errors=0, last_frame_id=-1)
        self.state = INIT
        self.status: Block | None = None
        self.control: Block | None = None

    # ---------------------------------------------------------------- plumbing
    def _attach(self) -> None:
        layout, run_id, name = self.ctx.layout, self.ctx.run_id, self.ctx.config.name
        self.status = Block.attach(layout.blocks[f"status_{name}"], run_id)
        self.control = Block.attach(layout.blocks["control"], run_id)
        role = self.role
        for b in role.outputs:
            spec = layout.blocks[b]
            if spec.writer != name:
                raise RuntimeError(
                    f"role '{name}' outputs block '{b}', but the layout says its writer is '{spec.writer}'"
                )
            role.writers[b] = Block.attach(spec, run_id)
        for b in [*role.inputs, *([role.answer] if role.answer else [])]:
            if b not in role.readers:
                role.readers[b] = role.writers.get(b) or Block.attach(layout.blocks[b], run_id)

    def _close(self) -> None:
        for b in {**self.role.readers, **self.role.writers}.values():
            b.close()
        for b in (self.status, self.control):
            if b is not None:
                b.close()

    def _on_signal(self, signum, frame) -> None:
        self._signal_stop = True
        # a role stuck in teardown must not outlive the request by long
        signal.alarm(max(3, int(self.ctx.config.stop_timeout_s) + 1))

    def stop_requested(self) -> bool:
        if self._signal_stop:
            return True
        now = time.monotonic()
        if now - self._last_control < 0.02:
            return False
        self._last_control = now
        if self.supervisor_pid is not None and (
            os.getppid() != self.supervisor_pid if self.is_parent else not pid_alive(self.supervisor_pid)
        ):
            self.ctx.log.warning("supervisor %d is gone; stopping", self.supervisor_pid)
            self._signal_stop = True
            return True
        snap = self.control.read()
        if snap is None:
            return False
        return bool(int(snap.data["stop_request"]) or int(snap.data["stop_mask"]) >> self.ctx.index & 1)

    def _tick_limit(self) -> int:
        snap = self.control.read()
        return -1 if snap is None else int(snap.data["lockstep_tick_limit"])

    def beat(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last_beat < self.heartbeat_s:
            return
        dt = now - self._last_beat if self._last_beat else 0.0
        steps = self.counters["steps"]
        rate = (steps - self._steps_at_beat) / dt if dt > 0 else 0.0
        self._steps_at_beat, self._last_beat = steps, now
        k = min(self._n, self._durations.size)
        if k:
            p50, p99 = np.percentile(self._durations[:k], [50, 99]) * 1e3
        else:
            p50 = p99 = 0.0
        readers = self.role.readers.values()
        self.status.write(
            {
                "state": np.int32(self.state),
                "pid": np.int64(os.getpid()),
                "heartbeat_ns": np.int64(time.monotonic_ns()),
                "steps": np.uint64(steps),
                "loop_rate_hz": np.float32(rate),
                "loop_p50_ms": np.float32(p50),
                "loop_p99_ms": np.float32(p99),
                "stale_inputs": np.uint64(self.counters["stale_inputs"]),
                "read_retries": np.uint64(sum(r.retries for r in readers)),
                "read_failures": np.uint64(sum(r.failures for r in readers)),
                "errors": np.uint64(self.counters["errors"]),
                "last_frame_id": np.int64(self.counters["last_frame_id"]),
            }
        )

    def _set_state(self, state: int) -> None:
        self.state = state
        self.beat(force=True)

    def _wait(self, until_s: float) -> None:
        """Sleep until a monotonic time, in slices, beating and watching for stop."""
        while True:
            if self.stop_requested():
                raise StopRequested
            left = until_s - time.monotonic()
            if left <= 0:
                return
            self.beat()
            time.sleep(min(left, 0.02))

    def _poll(self, done, poll_s: float = 200e-6, timeout_s: float | None = None):
        """Wait until ``done()`` returns something truthy (returned) or ``timeout_s`` passes (None);
        beat and watch for stop meanwhile."""
        prev_state = self.state
        waited = False
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            result = done()
            if result:
                if waited:
                    self.state = prev_state
                return result
            if self.stop_requested():
                raise StopRequested
            if deadline is not None and time.monotonic() > deadline:
                self.state = prev_state
                return None
            if not waited:
                waited, self.state = True, WAITING
            self.beat()
            time.sleep(poll_s)

    # ---------------------------------------------------------------- inputs
    def _read_inputs(self, lockstep_frame: int | None) -> dict[str, Snapshot | None]:
        out = {}
        for name, reader in self.role.readers.items():
            if name not in self.role.inputs:
                continue
            if name in self.role.latest_inputs:
                out[name] = reader.read() if lockstep_frame is not None else reader.read_fresh()
            elif lockstep_frame is None:
                out[name] = reader.read_fresh()
            else:
                out[name] = self._poll(lambda r=reader: _snapshot_of_frame(r, lockstep_frame))
        return out

    def _usable(self, inputs: dict[str, Snapshot | None]) -> list[str]:
        return [n for n in self.role.required if inputs.get(n) is None or not inputs[n].valid]

    def _run_step(self, inputs: dict[str, Snapshot | None]) -> None:
        t0 = time.perf_counter()
        missing = self._usable(inputs)
        if missing:
            self.counters["stale_inputs"] += 1
            self.role.on_unusable_inputs(inputs, missing)
        else:
            self.role.step(inputs)
        self._durations[self._n % self._durations.size] = time.perf_counter() - t0
        self._n += 1
        self.counters["steps"] += 1
        frames = [s.frame_id for s in inputs.values() if s is not None]
        self.counters["last_frame_id"] = max(frames) if frames else self.role.frame_id
        self.beat()

    # ---------------------------------------------------------------- main
    def run(self) -> int:
        """Attach, setup, loop, teardown. Returns the process exit code (0: stopped on request)."""
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
        code = 0
        try:
            self._attach()
            self._set_state(SETUP)
            self.role.setup()
            self._resume_frame_counter()
            self._set_state(RUNNING)
            with contextlib.suppress(StopRequested):
                self._loop()
            self._set_state(STOPPING)
        except Exception:
            self.ctx.log.exception("role '%s' failed", self.ctx.config.name)
            self.counters["errors"] += 1
            code = 1
            if self.status is not None:
                self._set_state(FAILED)
        finally:
            try:
                if self.state != INIT:
                    self.role.teardown()
            except Exception:
                self.ctx.log.exception("teardown of '%s' failed", self.ctx.config.name)
                code = code or 1
            if code == 0 and self.status is not None:
                self._set_state(STOPPED)
            self._close()
            for s, h in old.items():
                signal.signal(s, h)
        return code

    def _resume_frame_counter(self) -> None:
        # a restarted source continues after the last frame it published, so that triggered
        # roles (which wait for a newer frame_id) and the lockstep answer keep working
        role = self.role
        if role.trigger is None and role.outputs:
            out = role.writers[role.outputs[0]]
            if out.publish_count:
                role.frame_id = out.latest_meta()[2] + 1

    def _loop(self) -> None:
        role = self.role
        lockstep = self.ctx.clock == "lockstep"
        next_t = time.monotonic()
        last_trigger_frame = -1
        last_count = 0
        trigger_age_s = self.ctx.layout.blocks[role.trigger].max_age_ms * 1e-3 if role.trigger else None
        while not self.stop_requested():
            if role.trigger is None:
                if lockstep and role.clock_owner:
                    limit = self._tick_limit()
                    if 0 <= limit <= role.frame_id:
                        self._poll(lambda: False, poll_s=0.01)  # done: idle until stopped
                    self._run_step(self._read_inputs(None) if not role.inputs else self._read_inputs_any())
                    answer = role.readers[role.answer]
                    k = role.frame_id
                    self._poll(
                        lambda a=answer, k=k: a.publish_count and a.latest_meta()[2] >= k, poll_s=50e-6
                    )
                    role.frame_id += 1
                else:
                    self._wait(next_t)
                    self._run_step(self._read_inputs(None))
                    role.frame_id += 1
                    next_t += self.period_s
                    now = time.monotonic()
                    if next_t < now - self.period_s:  # fell behind: skip, do not burst
                        next_t = now
            else:
                trig = role.readers[role.trigger]
                if lockstep:

                    def newer(t=trig, last=last_trigger_frame):
                        if not t.publish_count:
                            return None
                        f = t.latest_meta()[2]
                        return f + 1 if f > last else None  # +1: frame 0 must be truthy

                    frame = self._poll(newer) - 1
                    inputs = self._read_inputs(frame)
                    last_trigger_frame = frame
                else:
                    # no new item within the trigger's max_age: step anyway, with the stale input
                    # missing, so that on_unusable_inputs runs (rl commands zero velocity)
                    self._poll(lambda t=trig, c=last_count: t.publish_count > c, timeout_s=trigger_age_s)
                    last_count = trig.publish_count
                    inputs = self._read_inputs(None)
                self._run_step(inputs)

    def _read_inputs_any(self) -> dict[str, Snapshot | None]:
        # the clock owner's own inputs (e.g. the sim reading r1_action) are latest-value
        return {n: self.role.readers[n].read() for n in self.role.inputs}


def _snapshot_of_frame(reader: Block, frame_id: int) -> Snapshot | None:
    """The reader's latest snapshot if it carries ``frame_id`` (or a later one), else None."""
    if not reader.publish_count or reader.latest_meta()[2] < frame_id:
        return None
    return reader.read()
