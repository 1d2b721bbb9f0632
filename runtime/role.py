"""The process role: a class with setup / step / teardown, and the loop that runs it.

docs/runtime.md "Processes and the supervisor" and "Clocks". A role declares its
:class:`~avsn.runtime.wiring.Wiring` (the blocks it reads, the ``required`` ones, the blocks it
writes, what drives it) and is stepped in one of four modes (:meth:`RoleLoop._mode`):

* realtime source (no trigger): stepped at ``rate_hz`` on an absolute schedule;
* realtime triggered (``trigger = "<input block>"``): stepped once per new item of that input,
  and also when none came for the trigger's ``max_age_ms`` (the step then finds the input stale
  and ``on_unusable_inputs`` runs: this is how rl stops the robot when perception stalls);
* lockstep clock owner (a source with an ``answer`` block): frame k+1 is emitted only after
  ``answer`` carries frame_id k, so the whole pipeline advances one frame at a time, as fast as it
  computes (no wall-clock freshness);
* lockstep triggered: waits for the trigger's next frame, then for every other input (except the
  ``latest`` ones, read as they are) to carry the same ``frame_id``.

Every wait sleeps in the kernel on the awaited block's publish counter (a futex) and is woken by
its write, in slices of :data:`WAIT_SLICE_S` to beat and to watch for stop. The loop writes the
role's status block (state, pid, heartbeat, counters, loop rate, step time p50/p99) at least every
``heartbeat_s``, stops when the control block asks (run-wide or this role's bit), on
SIGTERM/SIGINT, or when its supervisor is gone.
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

from . import memory, memtrace
from .block import Block
from .layout import Layout
from .run_config import RoleConfig
from .shm import pid_alive
from .snapshot import ReadOutcome
from .states import RoleState
from .wiring import Wiring

EXIT_SUPERVISOR_GONE = 3  # the process exit code of a role whose supervisor died under it
WAIT_SLICE_S = 0.02  # a waiting role wakes this often to beat and to look at the control block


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
    """Base class of every process role. Subclasses set ``self.wiring`` in ``__init__``.

    Override ``setup()`` (load models, open files: anything slow belongs here, not in the module
    import), ``step(inputs)`` and ``teardown()``. ``inputs`` maps each input block name to a
    :data:`~avsn.runtime.snapshot.ReadOutcome`: a :class:`Snapshot`, or a falsy ``Empty`` /
    ``Stale`` / ``Torn``. A step runs only when every ``required`` input is a valid snapshot,
    otherwise ``on_unusable_inputs`` runs (default: skip and count). Write outputs with
    :meth:`write`. Sources use ``self.frame_id`` (the loop's frame counter) for what they emit.

    ``validate_params`` is called by the supervisor before anything of the run exists: refuse bad
    parameters there (unknown names, missing files) with :class:`RoleParamsError`.
    """

    Params: type = NoParams

    def __init__(self, ctx: RoleContext, params: Any):
        self.ctx = ctx
        self.params = params
        self.log = ctx.log
        self.wiring = Wiring()
        self.frame_id = 0
        self.readers: dict[str, Block] = {}
        self.writers: dict[str, Block] = {}

    @classmethod
    def validate_params(cls, params: Any) -> None:
        """Raise :class:`RoleParamsError` for parameters that cannot work (cheap: no model loads)."""

    # -- to override
    def setup(self) -> None:
        pass

    def step(self, inputs: dict[str, ReadOutcome]) -> None:
        raise NotImplementedError

    def teardown(self) -> None:
        pass

    def on_unusable_inputs(self, inputs: dict[str, ReadOutcome], unusable: list[str]) -> None:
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
        self.supervisor_gone = False
        self._durations = np.zeros(256, np.float64)
        self._n = 0
        self._steps_at_beat = 0
        self._last_beat = 0.0
        self._last_control = 0.0
        self._next_trim = time.monotonic() + memory.TRIM_PERIOD_S
        self._memtrace: memtrace.MemoryTrace | None = None  # AVSN_MEMTRACE: started after setup
        self.counters = dict(steps=0, stale_inputs=0, errors=0, last_frame_id=-1)
        self.state = RoleState.INIT
        self.status: Block | None = None
        self.control: Block | None = None

    # ---------------------------------------------------------------- plumbing
    def _attach(self) -> None:
        layout, run_id, name = self.ctx.layout, self.ctx.run_id, self.ctx.config.name
        wiring = self.role.wiring
        wiring.check(name, layout, self.role)  # WiringError before any block is touched
        self.status = Block.attach(layout.blocks[f"status_{name}"], run_id)
        self.control = Block.attach(layout.blocks["control"], run_id)
        role = self.role
        for b in wiring.outputs:
            role.writers[b] = Block.attach(layout.blocks[b], run_id)
        for b in [*wiring.inputs, *([wiring.answer] if wiring.answer else [])]:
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
            self.supervisor_gone = True
            return True
        snap = self.control.read()
        if not snap:
            return False
        return bool(int(snap.data["stop_request"]) or int(snap.data["stop_mask"]) >> self.ctx.index & 1)

    def _tick_limit(self) -> int:
        snap = self.control.read()
        return int(snap.data["lockstep_tick_limit"]) if snap else -1

    def beat(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last_beat < self.heartbeat_s:
            return
        dt = now - self._last_beat if self._last_beat else 0.0
        steps = self.counters["steps"]
        rate = (steps - self._steps_at_beat) / dt if dt > 0 else 0.0
        self._steps_at_beat, self._last_beat = steps, now
        k = min(self._n, self._durations.size)
        p50, p99 = np.percentile(self._durations[:k], [50, 99]) * 1e3 if k else (0.0, 0.0)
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

    def _set_state(self, state: RoleState) -> None:
        self.state = state
        self.beat(force=True)

    # ---------------------------------------------------------------- waits
    def _sleep_until(self, until_s: float) -> None:
        """Sleep until a monotonic time, in slices, beating and watching for stop."""
        while True:
            if self.stop_requested():
                raise StopRequested
            left = until_s - time.monotonic()
            if left <= 0:
                return
            self.beat()
            time.sleep(min(left, WAIT_SLICE_S))

    def _await_count(self, block: Block, count: int, timeout_s: float | None = None) -> bool:
        """Wait until ``block`` has more than ``count`` writes; ``False`` after ``timeout_s``."""
        return self._await(block, lambda: block.publish_count > count, timeout_s)

    def _await_frame(self, block: Block, frame_id: int) -> None:
        """Wait until ``block``'s latest write carries ``frame_id`` or a later one."""
        self._await(block, lambda: block.publish_count > 0 and block.latest_meta().frame_id >= frame_id)

    def _await(self, block: Block, ready, timeout_s: float | None = None) -> bool:
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        prev, waited = self.state, False
        try:
            while True:
                count = block.publish_count  # before ready(): a write in between ends the wait
                if ready():
                    return True
                if self.stop_requested():
                    raise StopRequested
                left = WAIT_SLICE_S if deadline is None else min(WAIT_SLICE_S, deadline - time.monotonic())
                if left <= 0:
                    return False
                if not waited:
                    waited, self.state = True, RoleState.WAITING
                self.beat()
                block.wait_newer(count, left, self.ctx.config.wait)
        finally:
            if prev == RoleState.SETUP and self.state != prev:
                self._set_state(prev)  # the status block says so: no heartbeat expected in setup
            self.state = prev

    # ---------------------------------------------------------------- inputs and steps
    def _read_latest(self) -> dict[str, ReadOutcome]:
        """Realtime inputs: fresh (within their max_age) or a Stale outcome; feedback as it is."""
        w = self.role.wiring
        readers = self.role.readers
        return {n: readers[n].read() if n in w.latest else readers[n].read_fresh() for n in w.inputs}

    def _read_frame(self, frame_id: int) -> dict[str, ReadOutcome]:
        """Lockstep inputs: each (except ``latest`` ones) once it carries ``frame_id``."""
        w = self.role.wiring
        out = {}
        for name in w.inputs:
            reader = self.role.readers[name]
            if name not in w.latest:
                self._await_frame(reader, frame_id)
            out[name] = reader.read()
        return out

    def _unusable(self, inputs: dict[str, ReadOutcome]) -> list[str]:
        """The required inputs without a valid snapshot."""
        return [n for n in self.role.wiring.required if not (inputs[n].ok and inputs[n].valid)]

    def _run_step(self, inputs: dict[str, ReadOutcome]) -> None:
        t0 = time.perf_counter()
        unusable = self._unusable(inputs)
        if unusable:
            self.counters["stale_inputs"] += 1
            self.role.on_unusable_inputs(inputs, unusable)
        else:
            self.role.step(inputs)
        self._durations[self._n % self._durations.size] = time.perf_counter() - t0
        self._n += 1
        if self.state == RoleState.SETUP:
            self._set_state(RoleState.RUNNING)
        self.counters["steps"] += 1
        if time.monotonic() >= self._next_trim:  # fragmentation, not live objects, grows RSS
            memory.trim()
            self._next_trim = time.monotonic() + memory.TRIM_PERIOD_S
        if self._memtrace is not None:
            self._memtrace.tick()
        frames = [s.frame_id for s in inputs.values() if s.ok]
        self.counters["last_frame_id"] = max(frames) if frames else self.role.frame_id
        self.beat()

    # ---------------------------------------------------------------- main
    def run(self) -> int:
        """Attach, setup, loop, teardown. Returns the process exit code (0: stopped on request)."""
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
        code = 0
        try:
            self._attach()
            self._set_state(RoleState.SETUP)
            self.role.setup()
            self._memtrace = memtrace.from_env(self.ctx.log)
            self._resume_frame_counter()
            # the state stays SETUP until the first step is done: a first step that builds a
            # world or loads a model lazily runs under startup_timeout_s, not the heartbeat's
            with contextlib.suppress(StopRequested):
                loop = self._mode()
                while not self.stop_requested():
                    loop()
            self._set_state(RoleState.STOPPING)
        except Exception:
            self.ctx.log.exception("role '%s' failed", self.ctx.config.name)
            self.counters["errors"] += 1
            code = 1
            if self.status is not None:
                self._set_state(RoleState.FAILED)
        finally:
            try:
                if self.state != RoleState.INIT:
                    self.role.teardown()
            except Exception:
                self.ctx.log.exception("teardown of '%s' failed", self.ctx.config.name)
                code = code or 1
            if code == 0 and self.status is not None:
                self._set_state(RoleState.STOPPED)
            self._close()
            for s, h in old.items():
                signal.signal(s, h)
        if code == 0 and self.supervisor_gone:
            code = EXIT_SUPERVISOR_GONE  # not stopped on request: the run died under us
        return code

    def _resume_frame_counter(self) -> None:
        # a restarted source continues after the last frame it published, so that triggered
        # roles (which wait for a newer frame_id) and the lockstep answer keep working
        w = self.role.wiring
        if w.trigger is None and w.outputs:
            out = self.role.writers[w.outputs[0]]
            if out.publish_count:
                self.role.frame_id = out.latest_meta().frame_id + 1

    def _mode(self):
        """The one-iteration method of this role's mode."""
        w, lockstep = self.role.wiring, self.ctx.clock == "lockstep"
        if w.trigger is None:
            self._next_t = time.monotonic()
            return self._clock_owner_step if lockstep and w.clock_owner else self._source_step
        self._last_trigger_frame = -1
        self._last_trigger_count = 0
        self._trigger_age_s = self.ctx.layout.blocks[w.trigger].max_age_ms * 1e-3
        return self._lockstep_step if lockstep else self._triggered_step

    def _source_step(self) -> None:
        self._sleep_until(self._next_t)
        self._run_step(self._read_latest())
        self.role.frame_id += 1
        self._next_t += self.period_s
        now = time.monotonic()
        if self._next_t < now - self.period_s:  # fell behind: skip, do not burst
            self._next_t = now

    def _clock_owner_step(self) -> None:
        limit = self._tick_limit()
        if 0 <= limit <= self.role.frame_id:
            self._sleep_until(float("inf"))  # done: idle until stopped
        readers = self.role.readers
        self._run_step({n: readers[n].read() for n in self.role.wiring.inputs})  # latest values
        self._await_frame(readers[self.role.wiring.answer], self.role.frame_id)
        self.role.frame_id += 1

    def _triggered_step(self) -> None:
        # no new item within the trigger's max_age: step anyway, with the stale input unusable,
        # so that on_unusable_inputs runs (rl commands zero velocity)
        trig = self.role.readers[self.role.wiring.trigger]
        self._await_count(trig, self._last_trigger_count, timeout_s=self._trigger_age_s)
        self._last_trigger_count = trig.publish_count
        self._run_step(self._read_latest())

    def _lockstep_step(self) -> None:
        trig = self.role.readers[self.role.wiring.trigger]
        self._await_frame(trig, self._last_trigger_frame + 1)
        frame = trig.latest_meta().frame_id
        self._last_trigger_frame = frame
        self._run_step(self._read_frame(frame))
