"""The supervisor: creates a run's blocks, starts its roles, watches them, stops and cleans up.

docs/runtime.md "The supervisor". One run:

1. ``prepare`` validates everything before anything exists in /dev/shm: the run config, the layout
   (plus the config's extra blocks and a status block per role), every role kind and its params.
2. ``start`` sweeps segments of dead runs, writes the manifest, creates every block and starts each
   role (except ``--except`` ones) as ``python -m avsn.runtime.cli proc ROLE --run ID --supervised``,
   the entry point of the debug launch ``avsn-proc``, in its own session (a terminal's Ctrl-C reaches
   only the supervisor, which then stops the roles in order) with its output in the run dir.
3. ``run`` polls every child every 10 ms (a dead one is seen within ~10 ms) and reads its heartbeat
   (a hung one, no beat for 2.5 heartbeat periods, is killed). A failed role restarts after an
   exponential backoff; more than ``max_restarts`` failures in ``window_s`` stop the whole run.
4. ``shutdown`` stops roles in reverse order (rl first, so the robot is told to stop before its
   inputs go away): control-block request, then SIGTERM, then SIGKILL; then unlinks every segment.

A child notices its supervisor's death at once (PR_SET_PDEATHSIG -> SIGTERM, plus a parent-pid
check in the loop), so killing the supervisor with SIGKILL leaves no role behind; the segments it
leaves are swept by the next start (or ``avsn-supervisor clean``).
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import subprocess
import sys
import time

import numpy as np

from avsn.config import to_dict

from . import manifest as mf
from . import memory, semaphores
from .block import Block
from .child import Child, tail_of
from .cleanup import sweep_dead_runs, write_run_record
from .layout import MAX_ROLES
from .run_config import RunConfig
from .run_summary import FrameCounter, failure_summary
from .shm import list_segments, pid_alive
from .states import ChildState, RoleState, RunState
from .status_view import StatusView
from .validate import UsageError, validate_run

log = logging.getLogger("avsn.supervisor")
PENDING, RUNNING, BACKOFF, EXTERNAL, STOPPED, FAILED = ChildState
POLL_S = 0.01


class Supervisor:
    def __init__(
        self,
        config: RunConfig,
        config_path: str,
        run_id: str | None = None,
        except_roles: tuple[str, ...] = (),
        duration_s: float | None = None,
        out=None,
        live: bool | None = None,
    ):
        self.config = config
        self.config_path = config_path
        self.run_id = run_id or time.strftime("%Y%m%d-%H%M%S") + f"-{os.getpid() % 100000}"
        self.except_roles = tuple(except_roles)
        self.duration_s = duration_s
        self.out = out if out is not None else sys.stdout
        self.live = self.out.isatty() if live is None else live
        self.children: list[Child] = []
        self.blocks: dict[str, Block] = {}
        self.events: list[str] = []
        self._stop_reason: str | None = None
        self._failure: str | None = None
        self._last_control_write = 0.0
        self._manifest_written = False
        self.frames_line = ""

    # ------------------------------------------------------------------ prepare
    def prepare(self) -> None:
        """Validate everything; raise UsageError naming the bad input. Creates nothing."""
        self.layout, self.role_params = validate_run(self.config, self.run_id, self.except_roles)

    # ------------------------------------------------------------------ start
    def start(self) -> None:
        swept = sweep_dead_runs() + semaphores.sweep()
        if swept:
            self._event(f"swept {len(swept)} segment(s) and semaphore(s) of dead runs")
        leftovers = list_segments(self.run_id)
        if leftovers:
            raise UsageError(f"segments of run '{self.run_id}' exist and are in use: {leftovers[0]} ...")
        rdir = mf.run_dir(self.run_id)
        rdir.mkdir(parents=True, exist_ok=True)
        write_run_record(rdir, os.getpid())  # clean removes this dir only once the run ended clean
        self._rdir = rdir
        for i, r in enumerate(self.config.roles):
            self.children.append(Child(r.name, i, r, r.name in self.except_roles, rdir / f"{r.name}.log"))
        manifest = {
            "run_id": self.run_id,
            "supervisor_pid": os.getpid(),
            "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "config_path": str(self.config_path),
            "config": to_dict(self.config),
            "layout": self.layout.to_dict(),
            "clock": self.config.clock,
            "roles": [
                {
                    "name": c.name,
                    "kind": c.config.kind,
                    "index": c.index,
                    "external": c.external,
                    "log": str(c.log_path),
                    "policy": c.config.params.get("policy"),  # the status table names who drives
                    "expected_hz": c.config.expected_hz,
                }
                for c in self.children
            ],
            "segments": [f"avsn.{self.run_id}.{b}" for b in self.layout.blocks],
            "python": sys.executable,
        }
        mf.write_manifest(self.run_id, manifest)  # before the segments: a sweep never takes a starting run
        self._manifest_written = True
        try:
            for name, spec in self.layout.blocks.items():
                self.blocks[name] = Block.create(spec, self.run_id)
        except Exception:
            self._unlink_all()
            mf.remove_manifest(self.run_id)
            raise
        self._write_control(run_state=RunState.STARTING, force=True)
        for c in self.children:
            if c.external:
                c.state = EXTERNAL
                self._event(f"{c.name}: external (start it with: avsn-proc {c.name} --run {self.run_id})")
            else:
                self._spawn(c)
        self._write_control(run_state=RunState.RUNNING, force=True)

    def _spawn(self, c: Child) -> None:
        cmd = [sys.executable, "-m", "avsn.runtime.cli", "proc", c.name, "--run", self.run_id, "--supervised"]
        env = {
            **memory.ROLE_ENV,
            **os.environ,
            "AVSN_SUPERVISOR_PID": str(os.getpid()),
            "PYTHONUNBUFFERED": "1",
        }
        with open(c.log_path, "ab") as logf:
            c.proc = subprocess.Popen(
                cmd,
                stdin=subprocess.DEVNULL,
                stdout=logf,
                stderr=subprocess.STDOUT,
                env=env,
                start_new_session=True,
            )
        c.state = RUNNING
        c.started_at = time.monotonic()
        self._write_control(force=True)

    # ------------------------------------------------------------------ control block
    def _write_control(
        self, run_state: int | None = None, stop_request: int = 0, force: bool = False
    ) -> None:
        now = time.monotonic()
        if not force and now - self._last_control_write < 0.1:
            return
        self._last_control_write = now
        if run_state is not None:
            self._run_state = run_state
        pids = np.zeros(MAX_ROLES, np.int64)
        states = np.zeros(MAX_ROLES, np.int32)
        restarts = np.zeros(MAX_ROLES, np.int32)
        mask = 0
        for c in self.children:
            pids[c.index] = c.proc.pid if c.proc is not None and c.proc.poll() is None else 0
            states[c.index] = c.state
            restarts[c.index] = c.restarts
            if c.state == STOPPED:
                mask |= 1 << c.index
        self.blocks["control"].write(
            {
                "run_state": np.int32(self._run_state),
                "clock_mode": np.int32(1 if self.config.clock == "lockstep" else 0),
                "stop_request": np.int32(stop_request or getattr(self, "_stop_all", 0)),
                "stop_mask": np.uint64(mask | getattr(self, "_stop_mask", 0)),
                "lockstep_tick_limit": np.int64(self.config.lockstep_tick_limit),
                "supervisor_pid": np.int64(os.getpid()),
                "role_pid": pids,
                "role_state": states,
                "role_restarts": restarts,
            }
        )

    # ------------------------------------------------------------------ run
    def _event(self, text: str) -> None:
        line = time.strftime("%H:%M:%S ") + text
        self.events.append(line)
        log.info(text)

    def _on_signal(self, signum, frame) -> None:
        self._stop_reason = signal.Signals(signum).name

    def request_stop(self, reason: str) -> None:
        self._stop_reason = reason

    def run(self) -> int:
        """Start, supervise until duration / signal / failure, shut down. Returns the exit code."""
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        view = None
        usage_error = None
        try:
            self.start()
            view = StatusView(
                self.run_id,
                self.layout,
                [
                    {
                        "name": c.name,
                        "index": c.index,
                        "policy": c.config.params.get("policy"),
                        "expected_hz": c.config.expected_hz,
                    }
                    for c in self.children
                ],
            )
            t0 = self._t0 = time.monotonic()
            self._frames = FrameCounter(self.blocks, self.children)
            next_show = t0 + (0.5 if self.live else 2.0)
            while self._stop_reason is None:
                now = time.monotonic()
                if self.duration_s is not None and now - t0 >= self.duration_s:
                    self._stop_reason = f"duration {self.duration_s:g} s reached"
                    break
                self._watch(now)
                self._frames.update(now)
                if self._failure:
                    break
                self._write_control()
                if now >= next_show:
                    self._show(view, now - t0)
                    next_show = now + (self.config.status_interval_s if self.live else 5.0)
                time.sleep(POLL_S)
            if view is not None:
                self._show(view, time.monotonic() - t0)
        except UsageError as e:  # found only at start (e.g. the run id's segments are in use)
            usage_error = str(e)
        except Exception as e:
            self._failure = self._failure or f"supervisor error: {e!r}"
            log.exception("supervisor error")
        finally:
            if view is not None:
                view.close()
            self.shutdown()
            for s, h in old.items():
                signal.signal(s, h)
        if usage_error:
            print(f"avsn-supervisor: error: {usage_error}", file=sys.stderr)
            return 2
        if self.frames_line:
            print(f"avsn-supervisor: {self.frames_line}", file=self.out)
        # restarted roles: the run went on, but it did not run as configured
        self._failure = self._failure or failure_summary(self.children)
        self._record_outcome("failed" if self._failure else "clean")
        if self._failure:
            print(f"avsn-supervisor: run {self.run_id} stopped ({self._stop_reason or 'failure'}), "
                  f"but: {self._failure}", file=sys.stderr)  # fmt: skip
            return 1
        print(f"avsn-supervisor: run {self.run_id} stopped cleanly ({self._stop_reason})", file=self.out)
        return 0

    def _record_outcome(self, outcome: str) -> None:
        rdir = getattr(self, "_rdir", None)
        if rdir is not None:
            with contextlib.suppress(OSError):
                write_run_record(rdir, os.getpid(), outcome)

    def _show(self, view: StatusView, uptime_s: float) -> None:
        header = f"run {self.run_id}  clock {self.config.clock}  uptime {uptime_s:6.1f} s  (Ctrl-C stops)"
        text = view.render(header, self.events)
        if self.live:
            self.out.write("\x1b[H\x1b[J" + text + "\n")
        else:
            self.out.write(text + "\n\n")
        self.out.flush()

    def _watch(self, now: float) -> None:
        for c in self.children:
            if c.state == RUNNING:
                code = c.proc.poll()
                if code is not None:
                    how = f"exit code {code}" if code >= 0 else f"killed by {signal.Signals(-code).name}"
                    self._failed(c, now, how)
                    continue
                hung = self._hung(c, now)
                if hung:
                    c.proc.kill()
                    c.proc.wait()
                    self._failed(c, now, hung)
                    continue
                if c.consecutive and now - c.started_at > self.config.restart.healthy_after_s:
                    c.consecutive = 0
            elif c.state == BACKOFF and now >= c.restart_at:
                c.restarts += 1
                self._event(f"{c.name}: restart {c.restarts}")
                self._spawn(c)

    def _hung(self, c: Child, now: float) -> str | None:
        snap = self.blocks[f"status_{c.name}"].read()
        cfg = c.config
        beat_ok = snap.ok and int(snap.data["pid"]) == c.proc.pid
        if not beat_ok or not RoleState(int(snap.data["state"])).beating:  # in setup
            if now - c.started_at > cfg.startup_timeout_s:
                return f"hung: no heartbeat {cfg.startup_timeout_s:g} s after start"
            return None
        age_s = (time.monotonic_ns() - int(snap.data["heartbeat_ns"])) * 1e-9
        if age_s > 2.5 * cfg.heartbeat_s:
            period_ms = cfg.heartbeat_s * 1e3
            return f"hung: no heartbeat for {age_s * 1e3:.0f} ms (heartbeat period {period_ms:.0f} ms)"
        return None

    def _failed(self, c: Child, now: float, how: str) -> None:
        c.last_reason = how
        c.failures.append(now)
        policy = self.config.restart
        while c.failures and now - c.failures[0] > policy.window_s:
            c.failures.popleft()
        if len(c.failures) > policy.max_restarts:
            c.state = FAILED
            self._failure = (
                f"role '{c.name}' failed {len(c.failures)} times within {policy.window_s:g} s "
                f"(restart budget {policy.max_restarts}); last failure: {how}; log: {c.log_path}"
            )
            self._event(self._failure)
            tail = tail_of(c.log_path)
            if tail:
                print(f"--- last lines of {c.log_path} ---\n{tail}", file=sys.stderr)
            return
        c.consecutive += 1
        delay = min(policy.backoff_initial_s * 2 ** (c.consecutive - 1), policy.backoff_max_s)
        c.state = BACKOFF
        c.restart_at = now + delay
        self._event(f"{c.name}: {how}; restarting in {delay:.2f} s")
        self._write_control(force=True)

    # ------------------------------------------------------------------ shutdown
    def shutdown(self) -> None:
        """Stop roles in reverse order, then unlink every segment and the manifest."""
        if self.blocks and hasattr(self, "_t0"):
            self._frames.update()
            self.frames_line = self._frames.line(time.monotonic() - self._t0)
        if "control" in self.blocks:
            self._stop_mask = 0
            self._write_control(run_state=RunState.STOPPING, force=True)
            for c in reversed(self.children):
                self._stop_child(c)
            self._stop_all = 1  # external (avsn-proc) roles see this and stop too
            self._write_control(run_state=RunState.STOPPED, force=True)
            self._wait_external()
        else:
            for c in reversed(self.children):
                self._stop_child(c)
        self._unlink_all()
        if self._manifest_written:
            mf.remove_manifest(self.run_id)

    def _stop_child(self, c: Child) -> None:
        if c.proc is None or c.proc.poll() is not None:
            if c.state not in (FAILED, EXTERNAL):
                c.state = STOPPED
            return
        self._stop_mask = getattr(self, "_stop_mask", 0) | (1 << c.index)
        if "control" in self.blocks:
            self._write_control(force=True)
        timeout = c.config.stop_timeout_s
        for sig, wait_s in ((None, timeout), (signal.SIGTERM, 1.0), (signal.SIGKILL, 5.0)):
            if sig is not None:
                c.proc.send_signal(sig)
            try:
                c.proc.wait(timeout=wait_s)
                break
            except subprocess.TimeoutExpired:
                self._event(
                    f"{c.name}: did not stop within {wait_s:g} s" + (f" of {sig.name}" if sig else "")
                )
        if c.state != FAILED:
            c.state = STOPPED

    def _wait_external(self, timeout_s: float = 3.0) -> None:
        deadline = time.monotonic() + timeout_s
        for c in self.children:
            if not c.external:
                continue
            snap = self.blocks[f"status_{c.name}"].read()
            pid = int(snap.data["pid"]) if snap else 0
            while pid and pid_alive(pid) and time.monotonic() < deadline:
                if snap and RoleState(int(snap.data["state"])).finished:
                    break
                time.sleep(0.02)
                snap = self.blocks[f"status_{c.name}"].read()

    def _unlink_all(self) -> None:
        for b in self.blocks.values():
            b.close()
            b.unlink()
        self.blocks = {}
