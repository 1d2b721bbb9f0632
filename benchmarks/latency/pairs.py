"""One sender and one receiver process per transport, payload, schedule, wait and scheduling policy:
the measurements."""

from __future__ import annotations

import multiprocessing as mp
import os
import tempfile
import time

import msgpack
import numpy as np

from avsn.runtime import sched, semaphores

from .payloads import stats
from .transport_blocks import BlocksEnd
from .transport_iceoryx2 import Iceoryx2End
from .transport_mp import PipeEnd, QueueEnd
from .transport_zmq import ZmqEnd

ENDS = {"blocks": BlocksEnd, "queue": QueueEnd, "pipe": PipeEnd, "zmq": ZmqEnd, "iceoryx2": Iceoryx2End}


def available(name: str) -> str | None:
    """None if usable, else why not."""
    try:
        if name == "zmq":
            import zmq  # noqa: F401
        elif name == "iceoryx2":
            import iceoryx2  # noqa: F401
    except ImportError as e:
        return f"not installed ({e.name}); pip install -e '.[bench]'"
    return None


# ---------------------------------------------------------------------- the two processes
def _pong_main(transport, cfg, ctrl):
    """Side B: receive, stamp t1 (copy done), echo. Reports one-way latencies and CPU use."""
    sched.apply(cfg["scheduling"])  # before the first receive; the sender and the load stay fair
    end = ENDS[transport](cfg, "B")
    ctrl.send_bytes(b"ready")
    one_way = []
    cpu0, wall0 = time.process_time(), time.monotonic()
    while True:
        k, t0, payload = end.recv()
        t1 = time.monotonic_ns()
        if k < 0:
            break
        one_way.append(t1 - t0)
        end.send(k, t0, payload)
    cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
    end.close(owner=False)
    report = {"one_way_ns": np.asarray(one_way, np.int64).tobytes(), "cpu_s": cpu, "wall_s": wall}
    ctrl.send_bytes(msgpack.packb(report))


def parse_scheduling(text: str) -> sched.Scheduling:
    """``fair``, ``nice`` (-5), ``nice:-10``, ``fifo`` (priority 10) or ``fifo:20``; ValueError otherwise."""
    policy, _, arg = text.partition(":")
    if policy not in ("fair", "nice", "fifo") or (arg and policy == "fair"):
        raise ValueError(f"expected fair, nice[:NICE] or fifo[:PRIORITY], got {text!r}")
    try:
        value = int(arg) if arg else None
    except ValueError:
        raise ValueError(f"expected an integer after '{policy}:', got {arg!r}") from None
    if policy == "nice":
        return sched.Scheduling("nice", nice=-5 if value is None else value)
    if policy == "fifo":
        return sched.Scheduling("fifo", fifo_priority=10 if value is None else value)
    return sched.FAIR


def run_pair(transport, size_name, spec, n, schedule, rate_hz, wait, run_id, scheduling=sched.FAIR) -> dict:
    """One sender (this process, fair) and one receiver under ``scheduling``, as in a pipeline whose
    latency-critical readers (fusion, rl) ask for a policy while the writers stay fair."""
    ctx = mp.get_context("spawn")
    cfg = {
        "spec": spec,
        "nbytes": spec.payload_bytes,
        "run_id": run_id,
        "wait": wait,
        "scheduling": scheduling,
    }
    if transport == "queue":
        cfg["objs"] = (ctx.Queue(), ctx.Queue())
        semaphores.record(*cfg["objs"])  # swept by the next run / avsn-supervisor clean if we are killed
    elif transport == "pipe":
        cfg["objs"] = ctx.Pipe()
    elif transport == "zmq":
        cfg["endpoint"] = f"ipc://{tempfile.gettempdir()}/avsn-bench-{os.getpid()}-{size_name}.ipc"
    elif transport == "iceoryx2":
        cfg["service"] = f"avsn-bench-{os.getpid()}-{size_name}-{schedule}"
    a = ENDS[transport](cfg, "A")
    ctrl_a, ctrl_b = ctx.Pipe()
    b = ctx.Process(target=_pong_main, args=(transport, cfg, ctrl_b), daemon=True)
    b.start()
    try:
        if not ctrl_a.poll(60):
            raise RuntimeError(f"{transport}: the receiving process did not come up")
        ctrl_a.recv_bytes()
        warmup = max(10, n // 20)
        rtt, late = [], 0
        period_ns = int(1e9 / rate_hz)
        start = time.monotonic_ns() + 5_000_000
        for k in range(warmup + n):
            if schedule == "paced":
                slot = start + k * period_ns
                while True:
                    now = time.monotonic_ns()
                    if now >= slot:
                        break
                    if slot - now > 300_000:
                        time.sleep((slot - now - 200_000) * 1e-9)
                late += (now - slot) > period_ns // 2
            t0 = time.monotonic_ns()
            a.send(k, t0)
            kk, _, _ = a.recv()
            t2 = time.monotonic_ns()
            if kk != k:
                raise RuntimeError(f"{transport}: echo of frame {kk}, expected {k}")
            if k >= warmup:
                rtt.append(t2 - t0)
        a.send(-1, time.monotonic_ns())
        report = msgpack.unpackb(ctrl_a.recv_bytes())
        one_way = np.frombuffer(report["one_way_ns"], np.int64)[warmup:]
        cpu, wall = report["cpu_s"], report["wall_s"]
        b.join(10)
    finally:
        if b.is_alive():
            b.kill()
        a.close(owner=True)
    return {
        "transport": transport,
        "payload": size_name,
        "bytes": spec.payload_bytes,
        "schedule": schedule,
        "rate_hz": rate_hz if schedule == "paced" else None,
        "wait": wait if transport in ("blocks", "iceoryx2") else "blocking",
        "scheduling": scheduling.describe(),
        "n": len(rtt),
        "late": late,
        "one_way_us": stats(one_way),
        "rtt_us": stats(np.asarray(rtt)),
        "receiver_cpu": cpu / wall if wall > 0 else None,
        "_raw": (np.asarray(one_way), np.asarray(rtt), cpu, wall),
    }


def merge(runs: list[dict]) -> dict:
    """One result from several rounds of the same pair: percentiles over all their samples."""
    out = dict(runs[0])
    one_way = np.concatenate([r["_raw"][0] for r in runs])
    rtt = np.concatenate([r["_raw"][1] for r in runs])
    cpu, wall = sum(r["_raw"][2] for r in runs), sum(r["_raw"][3] for r in runs)
    out.update(
        n=int(rtt.size),
        late=sum(r["late"] for r in runs),
        rounds=len(runs),
        one_way_us=stats(one_way),
        rtt_us=stats(rtt),
        receiver_cpu=cpu / wall if wall > 0 else None,
    )
    out.pop("_raw")
    return out
