"""The benchmark sections beyond transport pairs: copy cost, supervisor detection, pipeline stages."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from avsn.runtime.block import Block
from avsn.runtime.layout import build_block_spec, layout_from_dict
from avsn.runtime.shm import list_segments, unlink_segment

from .payloads import fill, payload_specs, renamed, stats


def stop_run(sup: subprocess.Popen, run_id: str) -> None:
    """Stop a benchmark's supervisor (SIGTERM, then kill after 20 s) and unlink what it left."""
    sup.send_signal(signal.SIGTERM)
    try:
        sup.wait(20)
    except subprocess.TimeoutExpired:
        sup.kill()
    for name in list_segments(run_id):
        unlink_segment(name)


def copy_cost(reps: int, run_id: str) -> dict:
    """fisheye_frame: Block.write + Block.read(out=) against two np.copyto of the same bytes."""
    spec = payload_specs()["fisheye_frame"]
    data = fill(spec)
    w = Block.create(renamed(spec, "copy"), run_id)
    r = Block.attach(renamed(spec, "copy"), run_id)
    dst1 = {k: np.empty_like(v) for k, v in data.items()}
    dst2 = {k: np.empty_like(v) for k, v in data.items()}
    snap = None
    t_block, t_copy, t_alloc = [], [], []
    try:
        for i in range(reps + 10):
            t = time.perf_counter_ns()
            w.write(data, frame_id=i)
            snap = r.read(out=snap)
            t1 = time.perf_counter_ns()
            for k, v in data.items():
                np.copyto(dst1[k], v)
            for k in data:
                np.copyto(dst2[k], dst1[k])
            t2 = time.perf_counter_ns()
            w.write(data, frame_id=i)
            r.read()
            t3 = time.perf_counter_ns()
            if i >= 10:
                t_block.append(t1 - t)
                t_copy.append(t2 - t1)
                t_alloc.append(t3 - t2)
    finally:
        r.close()
        w.close()
        w.unlink()
    block_us, copy_us, alloc_us = (float(np.median(x)) * 1e-3 for x in (t_block, t_copy, t_alloc))
    return {
        "bytes": spec.payload_bytes,
        "write_read_us": block_us,
        "write_read_fresh_buffer_us": alloc_us,
        "two_copyto_us": copy_us,
        "ratio": block_us / copy_us,
        "ratio_fresh_buffer": alloc_us / copy_us,
        "reps": reps,
    }


# ---------------------------------------------------------------------- supervisor detection
DETECT_GRAPH = """
roles:
  - {name: source, kind: test_pattern, rate_hz: 100, heartbeat_s: HB}
  - {name: sink, kind: sink, heartbeat_s: HB, params: {input: bench_frame, verify: false}}
blocks:
  bench_frame: {writer: source, max_age_ms: 500, fields: {image: {dtype: uint8, shape: [16, 16, 3]}}}
  bench_answer:
    writer: sink
    max_age_ms: 500
    fields:
      answered_frame_id: {dtype: int64, shape: []}
      latency_ms: {dtype: float32, shape: []}
      frames_seen: {dtype: int64, shape: []}
      frames_skipped: {dtype: int64, shape: []}
      verify_failures: {dtype: int64, shape: []}
restart: {max_restarts: 100, window_s: 60, backoff_initial_s: 0.05, backoff_max_s: 0.1}
"""


def detection(trials: int, heartbeat_s: float) -> dict:
    """Time from SIGKILL / SIGSTOP of a role to the supervisor marking it failed (role_state)."""
    import signal

    from avsn.runtime.manifest import read_manifest

    tmp = Path(tempfile.mkdtemp(prefix="avsn-detect-"))
    cfg = tmp / "graph.yaml"
    cfg.write_text(DETECT_GRAPH.replace("HB", str(heartbeat_s)))
    run_id = f"detect{os.getpid()}"
    env = dict(os.environ, AVSN_RUN_DIR=str(tmp / "runs"))
    old_run_dir = os.environ.get("AVSN_RUN_DIR")
    os.environ["AVSN_RUN_DIR"] = env["AVSN_RUN_DIR"]  # read_manifest below looks there
    cmd = [sys.executable, "-m", "avsn.runtime.cli", "supervisor", "start", "--config", str(cfg)]
    sup = subprocess.Popen(
        [*cmd, "--run-id", run_id, "--no-live"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    result = {"heartbeat_s": heartbeat_s, "dead_ms": [], "hung_ms": []}
    control = None
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                m = read_manifest(run_id)
                layout = layout_from_dict(m["layout"])
                control = Block.attach(layout.blocks["control"], run_id)
                break
            except Exception:
                time.sleep(0.05)
        idx = next(r["index"] for r in m["roles"] if r["name"] == "sink")

        def state_pid():
            s = control.read()
            return int(s.data["role_state"][idx]), int(s.data["role_pid"][idx])

        for kind in ["dead"] * trials + ["hung"] * trials:
            t_end = time.monotonic() + 30
            while True:  # running, with a pid, and beating for a while
                st, pid = state_pid()
                if st == 1 and pid:
                    break
                if time.monotonic() > t_end:
                    raise RuntimeError("detect: the sink did not come back")
                time.sleep(0.01)
            time.sleep(max(0.5, 3 * heartbeat_s))
            t0 = time.monotonic_ns()
            os.kill(pid, signal.SIGKILL if kind == "dead" else signal.SIGSTOP)
            while state_pid()[0] == 1:
                time.sleep(0.0005)
            result[f"{kind}_ms"].append((time.monotonic_ns() - t0) * 1e-6)
            if kind == "hung":
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
    finally:
        if control is not None:
            control.close()
        stop_run(sup, run_id)
        shutil.rmtree(tmp, ignore_errors=True)
        if old_run_dir is None:
            os.environ.pop("AVSN_RUN_DIR", None)
        else:
            os.environ["AVSN_RUN_DIR"] = old_run_dir
    for kind in ("dead", "hung"):
        v = result[f"{kind}_ms"]
        result[f"{kind}_max_ms"] = max(v) if v else None
    result["hung_max_periods"] = result["hung_max_ms"] / (heartbeat_s * 1e3) if result["hung_ms"] else None
    return result


# ---------------------------------------------------------------------- pipeline stages
def pipeline(config: str | None, seconds: float) -> dict:
    """Run a graph under the supervisor and sample every block: publish_ns - capture_ns per stage."""

    from avsn.runtime.manifest import read_manifest

    run_id = f"pipe{os.getpid()}"
    cmd = [sys.executable, "-m", "avsn.runtime.cli", "supervisor", "start", "--run-id", run_id, "--no-live"]
    if config:
        cmd += ["--config", config]
    sup = subprocess.Popen(
        [*cmd, "--duration", str(seconds + 5)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    blocks, samples = {}, {}
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                m = read_manifest(run_id)
                layout = layout_from_dict(m["layout"])
                blocks = {
                    n: Block.attach(s, run_id)
                    for n, s in layout.blocks.items()
                    if n != "control" and "status_" not in n
                }
                break
            except Exception:
                time.sleep(0.05)
        deadline = time.monotonic() + 30  # every role up and publishing
        while blocks and time.monotonic() < deadline and not all(b.publish_count for b in blocks.values()):
            time.sleep(0.05)
        last = {n: -1 for n in blocks}
        samples = {n: [] for n in blocks}
        valid = dict.fromkeys(blocks, 0)
        t_start = time.monotonic()
        t_end = t_start + seconds
        while time.monotonic() < t_end:
            for n, b in blocks.items():
                number = b.latest_meta()[0]
                if number != last[n] and number:
                    s = b.read()
                    if s is not None:
                        last[n] = s.seq
                        valid[n] += int(s.valid)
                        if s.valid:
                            samples[n].append(s.publish_ns - s.capture_ns)
            time.sleep(0.0005)
        elapsed = time.monotonic() - t_start
    finally:
        for b in blocks.values():
            b.close()
        stop_run(sup, run_id)
    # rate_hz: valid publications per second, as sampled (a block published faster than the
    # 0.5 ms sampling loop would be undercounted; the pipeline's blocks run at 5-10 Hz)
    return {n: {"samples": len(v), "rate_hz": valid[n] / elapsed, **stats(v)} for n, v in samples.items()}


# ---------------------------------------------------------------------- report


IDLE_READER = """
import sys, time
from avsn.runtime.block import Block
from avsn.runtime.layout import build_block_spec
spec = build_block_spec("idle", [("x", "uint8", (64,))], writer="bench", max_age_ms=1000)
b = Block.attach(spec, sys.argv[1])
cpu0, t0 = time.process_time(), time.monotonic()
while time.monotonic() - t0 < float(sys.argv[3]):
    b.wait_newer(0, 0.02, sys.argv[2])  # the role loop's slice: wake, look at control, wait again
print((time.process_time() - cpu0) / (time.monotonic() - t0))
b.close()
"""


def idle_cpu(waits: list[str], seconds: float, run_id: str) -> dict[str, float]:
    """CPU share of a reader that waits on a block nobody writes, per wait mode (role-loop slices)."""
    spec = build_block_spec("idle", [("x", "uint8", (64,))], writer="bench", max_age_ms=1000)
    block = Block.create(spec, run_id)
    out = {}
    try:
        for wait in waits:
            res = subprocess.run(
                [sys.executable, "-c", IDLE_READER, run_id, wait, str(seconds)],
                capture_output=True, text=True, check=True, timeout=60 + seconds,
            )  # fmt: skip
            out[wait] = float(res.stdout.strip())
    finally:
        block.close()
        block.unlink()
    return out
