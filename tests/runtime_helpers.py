"""Shared helpers of the tests that run a supervisor: unique run ids, a /dev/shm sweep that always
runs, and :class:`Run`, a supervisor child process with handles on its blocks."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid

from avsn.runtime import Block
from avsn.runtime.layout import layout_from_dict
from avsn.runtime.manifest import read_manifest
from avsn.runtime.shm import list_segments, pid_alive, unlink_segment

CLI = [sys.executable, "-m", "avsn.runtime.cli"]


def unique_run_id(tag: str = "t") -> str:
    return f"{tag}{os.getpid()}-{uuid.uuid4().hex[:8]}"


def answer_block_yaml(max_age_ms: int = 500) -> str:
    """The sink role's ``bench_answer`` block (as in runtime/run_bench_graph.yaml), indented for a
    run config's ``blocks:``; the test graphs put it in with ``.format(answer=...)``."""
    fields = [
        "answered_frame_id: int64",
        "latency_ms: float32",
        "frames_seen: int64",
        "frames_skipped: int64",
    ]
    fields.append("verify_failures: int64")
    lines = [f"      {f.split(': ')[0]}: {{dtype: {f.split(': ')[1]}, shape: []}}" for f in fields]
    return "\n".join(
        ["  bench_answer:", "    writer: sink", f"    max_age_ms: {max_age_ms}", "    fields:", *lines]
    )


def sweep(run_id: str) -> list[str]:
    """Unlink whatever a test left behind for ``run_id``; returns what was there."""
    left = list_segments(run_id)
    for name in left:
        unlink_segment(name)
    return left


class Run:
    """A supervisor child process and handles on its blocks."""

    def __init__(self, tmp_path, config, run_id, *args):
        self.run_id = run_id
        self.out = open(tmp_path / f"{run_id}.out", "w+")  # noqa: SIM115 (closed in cleanup)
        self.err = open(tmp_path / f"{run_id}.err", "w+")  # noqa: SIM115
        self.proc = subprocess.Popen(
            [*CLI, "supervisor", "start", "--config", str(config), "--run-id", run_id, "--no-live", *args],
            stdout=self.out,
            stderr=self.err,
        )
        self.blocks: dict[str, Block] = {}
        self.seen_pids: set[int] = set()

    def wait_manifest(self, timeout=20.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                self.manifest = read_manifest(self.run_id)
                self.layout = layout_from_dict(self.manifest["layout"])
                # the supervisor creates blocks one by one after the manifest: wait for all of them
                # (control alone may come before the block a test reads next)
                if set(self.manifest["segments"]) <= set(list_segments(self.run_id)):
                    return self.manifest
            except Exception:
                pass
            assert self.proc.poll() is None, self.stderr()
            time.sleep(0.05)
        raise AssertionError("no manifest: " + self.stderr())

    def block(self, name):
        if name not in self.blocks:
            self.blocks[name] = Block.attach(self.layout.blocks[name], self.run_id)
        return self.blocks[name]

    def role_pids(self):
        snap = self.block("control").read()
        pids = {r["name"]: int(snap.data["role_pid"][r["index"]]) for r in self.manifest["roles"]}
        self.seen_pids |= {p for p in pids.values() if p}
        return pids

    def restarts(self, role):
        idx = next(r["index"] for r in self.manifest["roles"] if r["name"] == role)
        return int(self.block("control").read().data["role_restarts"][idx])

    def wait_for(self, cond, timeout=20.0, what="condition"):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = cond()
            if value:
                return value
            time.sleep(0.02)
        raise AssertionError(f"timed out waiting for {what}; stderr: {self.stderr()}")

    def answers(self):
        return self.block("bench_answer").publish_count

    def stderr(self):
        self.err.flush()
        self.err.seek(0)
        return self.err.read()

    def stdout(self):
        self.out.flush()
        self.out.seek(0)
        return self.out.read()

    def cleanup(self):
        for b in self.blocks.values():
            b.close()
        self.blocks = {}
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        for pid in self.seen_pids:
            if pid_alive(pid):
                os.kill(pid, signal.SIGKILL)
        sweep(self.run_id)
        self.out.close()
        self.err.close()


def record_lockstep_run(tmp_path, config_text: str, record, frames: int, tag: str, timeout=90.0) -> list:
    """Run ``config_text`` (a lockstep run whose rl role records to ``record``) until ``frames``
    steps are recorded; returns the first ``frames`` records, checked to be frames 0, 1, 2, ..."""
    from avsn.agent.role import read_recording

    config = tmp_path / f"run_{tag}.yaml"
    config.write_text(config_text)
    run = Run(tmp_path, config, unique_run_id(tag), "--duration", str(int(timeout) + 60))
    try:
        run.wait_manifest(timeout=30)
        run.wait_for(
            lambda: record.is_file() and len(read_recording(record)) >= frames,
            timeout=timeout,
            what=f"{frames} recorded rl steps",
        )
    finally:
        run.cleanup()
    recs = read_recording(record)[:frames]
    assert [r["frame_id"] for r in recs] == list(range(frames))
    return recs


# The lockstep pipeline (sim -> frame_acquisition -> fusion -> rl with a random policy that records
# what it saw) as a run-config template: {frames}, {cache}, {record}; tests append roles to it.
LOCKSTEP_PIPELINE = """
clock: lockstep
lockstep_tick_limit: {frames}
roles:
  - {{name: sim, kind: sim, heartbeat_s: 0.5, startup_timeout_s: 60, params: {{world: island, seed: 1}}}}
  - {{name: frame_acquisition, kind: frame_acquisition, heartbeat_s: 0.5, params: {{source: sim}}}}
  - name: fusion
    kind: fusion
    heartbeat_s: 0.5
    startup_timeout_s: 60
    params: {{detector: sim, depth: sim, lut_cache_dir: "{cache}"}}
  - name: rl
    kind: rl
    heartbeat_s: 0.5
    startup_timeout_s: 60
    params: {{policy: random, policy_params: {{seed: 3}}, record: "{record}"}}
"""
