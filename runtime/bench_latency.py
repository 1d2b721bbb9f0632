"""avsn-bench-latency: the block protocol against other transports, on the same payloads.

What is measured (all times CLOCK_MONOTONIC, comparable across processes):

* one-way latency: the sender stamps ``t0`` just before it hands the payload to the transport;
  the receiver, in another process, takes ``t1`` when it holds its own copy of the payload
  (``Block.read`` done, ``Queue.get`` / ``recv_bytes`` / ``recv`` returned, iceoryx2 sample copied
  out). One-way = t1 - t0.
* round trip (ping-pong): the receiver sends the payload straight back on a second channel; the
  sender takes ``t2`` when it holds its copy of the echo. RTT = t2 - t0.
* two schedules: ``paced`` (open loop: ping k leaves at t_start + k / rate, whatever happened
  before; the sender waits for each echo, and ``late`` counts pings that left after their slot)
  and ``back-to-back`` (the next ping leaves as soon as the echo is in).
* payloads: 64 B, the size of ``r1_observation``, the size of ``fisheye_frame``, 8 MiB. Our
  blocks carry the real multi-field layouts of those two blocks; the byte transports carry the same
  number of bytes.
* transports: our blocks, ``multiprocessing.Queue``, ``multiprocessing.Pipe`` (send_bytes), and
  with the ``bench`` extra the iceoryx2 Python binding (publish-subscribe, Slice[c_uint8]) and
  pyzmq (PAIR over ipc://). Missing ones are reported as skipped.
* a receiver that polls (blocks, iceoryx2) waits by ``spin`` (busy loop), ``yield``
  (sched_yield) or ``sleep`` (50 us); Queue, Pipe and zmq block in the kernel.
* the receiving process is started with multiprocessing's spawn context, because a
  ``multiprocessing.Queue`` or ``Pipe`` can only be handed to a child that way (pickled by
  multiprocessing itself, at start); results come back msgpack-encoded.

Also: ``copy`` (write + read of fisheye_frame in one process against two np.copyto of the same
bytes), ``detect`` (how fast the supervisor notices a SIGKILLed and a SIGSTOPped role) and
``pipeline`` (per-stage capture_ns -> publish_ns latency of a running graph).
Results print as a table and, with ``--json PATH``, as JSON.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import multiprocessing as mp
import os
import platform
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import msgpack
import numpy as np

from .block import Block
from .layout import build_block_spec, layout_from_dict, load_layout
from .shm import list_segments, unlink_segment

HDR = struct.Struct("<qq")  # frame k, t0_ns at the start of every byte payload
MiB = 1 << 20


# ---------------------------------------------------------------------- payloads
def payload_specs() -> dict[str, object]:
    layout = load_layout()
    return {
        "64B": build_block_spec("bench_64b", [("x", "uint8", (64,))], writer="bench", max_age_ms=1000),
        "r1_observation": layout.blocks["r1_observation"],
        "fisheye_frame": layout.blocks["fisheye_frame"],
        "8MiB": build_block_spec("bench_8mib", [("x", "uint8", (8 * MiB,))], writer="bench", max_age_ms=1000),
    }


def _fill(spec) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    out = {}
    for f in spec.fields.values():
        raw = rng.integers(0, 255, size=f.nbytes, dtype=np.uint8)
        out[f.name] = (
            raw.view(f.dtype).reshape(f.shape) if f.dtype.kind != "b" else raw.astype(bool)[: f.nbytes]
        )
        if f.dtype.kind == "b":
            out[f.name] = out[f.name].reshape(f.shape)
    return out


def _renamed(spec, name):
    fields = [(f.name, f.dtype.name, f.shape) for f in spec.fields.values()]
    return build_block_spec(name, fields, writer="bench", max_age_ms=1e6, slots=spec.slots)


def _waiter(strategy: str):
    if strategy == "spin":
        return lambda: None
    if strategy == "yield":
        return os.sched_yield
    return lambda: time.sleep(50e-6)


# ---------------------------------------------------------------------- endpoints
class BlocksEnd:
    """Ping block (A writes, B reads) and pong block (B writes, A reads)."""

    def __init__(self, cfg, side):
        self.cfg = cfg
        ping, pong = _renamed(cfg["spec"], "ping"), _renamed(cfg["spec"], "pong")
        make = Block.create if side == "A" else Block.attach
        self.ping, self.pong = make(ping, cfg["run_id"]), make(pong, cfg["run_id"])
        self.rx, self.tx = (self.pong, self.ping) if side == "A" else (self.ping, self.pong)
        self.data = _fill(cfg["spec"])
        self.seen = 0
        self.snap = None
        self.wait = _waiter(cfg["wait"])

    def send(self, k, t0, payload=None):
        self.tx.write(self.data if payload is None else payload, capture_ns=t0, frame_id=k)

    def recv(self):
        rx, wait = self.rx, self.wait
        while rx.publish_count == self.seen:
            wait()
        self.seen = rx.publish_count
        self.snap = rx.read(out=self.snap)
        return self.snap.frame_id, self.snap.capture_ns, self.snap.data

    def close(self, owner):
        for b in (self.ping, self.pong):
            b.close()
            if owner:
                b.unlink()


class BytesEnd:
    """Common part of the byte transports: a bytearray payload with (k, t0) in front."""

    def __init__(self, cfg):
        self.buf = bytearray(
            np.random.default_rng(0).integers(0, 255, cfg["nbytes"], dtype=np.uint8).tobytes()
        )

    def _stamp(self, k, t0):
        HDR.pack_into(self.buf, 0, k, t0)
        return self.buf

    # a transport supplies only how bytes go out and come in
    def _put(self, msg):
        raise NotImplementedError

    def _get(self):
        raise NotImplementedError

    def send(self, k, t0, payload=None):
        self._put(self._stamp(k, t0) if payload is None else payload)

    def recv(self):
        msg = self._get()
        k, t0 = HDR.unpack_from(msg, 0)
        return k, t0, msg

    def close(self, owner):
        pass


class QueueEnd(BytesEnd):
    def __init__(self, cfg, side):
        super().__init__(cfg)
        q_ping, q_pong = cfg["objs"]
        self.tx, self.rx = (q_ping, q_pong) if side == "A" else (q_pong, q_ping)

    def _put(self, msg):
        self.tx.put(msg)

    def _get(self):
        return self.rx.get()


class PipeEnd(BytesEnd):
    def __init__(self, cfg, side):
        super().__init__(cfg)
        self.conn = cfg["objs"][0 if side == "A" else 1]

    def _put(self, msg):
        self.conn.send_bytes(msg)

    def _get(self):
        return self.conn.recv_bytes()


class ZmqEnd(BytesEnd):
    def __init__(self, cfg, side):
        import zmq

        super().__init__(cfg)
        self.ctx = zmq.Context()
        self.sock = self.ctx.socket(zmq.PAIR)
        (self.sock.bind if side == "A" else self.sock.connect)(cfg["endpoint"])
        self.big = cfg["nbytes"] > 65536  # zero-copy send only pays off for large messages

    def _put(self, msg):
        self.sock.send(msg, copy=not self.big)

    def _get(self):
        return self.sock.recv(copy=True)

    def close(self, owner):
        self.sock.close(linger=0)
        self.ctx.term()


class Iceoryx2End(BytesEnd):
    def __init__(self, cfg, side):
        import iceoryx2 as iox2

        super().__init__(cfg)
        iox2.set_log_level(iox2.LogLevel.Error)
        n = cfg["nbytes"]
        self.n = n
        self.node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)

        def service(name):
            return (
                self.node.service_builder(iox2.ServiceName.new(name))
                .publish_subscribe(iox2.Slice[ctypes.c_uint8])
                .open_or_create()
            )

        ping, pong = service(cfg["service"] + "-ping"), service(cfg["service"] + "-pong")
        tx_s, rx_s = (ping, pong) if side == "A" else (pong, ping)
        self.pub = tx_s.publisher_builder().initial_max_slice_len(n).create()
        self.sub = rx_s.subscriber_builder().create()
        self.out = np.empty(n, np.uint8)
        self.wait = _waiter(cfg["wait"])

    def send(self, k, t0, payload=None):
        src = self._stamp(k, t0) if payload is None else payload
        sample = self.pub.loan_slice_uninit(self.n)
        ctypes.memmove(sample.payload_ptr, (ctypes.c_char * self.n).from_buffer(src), self.n)
        sample.assume_init().send()

    def recv(self):
        while True:
            sample = self.sub.receive()
            if sample is not None:
                break
            self.wait()
        ctypes.memmove(self.out.ctypes.data, sample.payload_ptr, self.n)
        del sample  # hand the chunk back to the publisher
        k, t0 = HDR.unpack_from(self.out, 0)
        return k, t0, self.out

    def close(self, owner):
        del self.pub, self.sub, self.node


ENDS = {"blocks": BlocksEnd, "queue": QueueEnd, "pipe": PipeEnd, "zmq": ZmqEnd, "iceoryx2": Iceoryx2End}


def _available(name: str) -> str | None:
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


def run_pair(transport, size_name, spec, n, schedule, rate_hz, wait, run_id) -> dict:
    ctx = mp.get_context("spawn")
    cfg = {"spec": spec, "nbytes": spec.payload_bytes, "run_id": run_id, "wait": wait}
    if transport == "queue":
        cfg["objs"] = (ctx.Queue(), ctx.Queue())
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
        "n": len(rtt),
        "late": late,
        "one_way_us": _stats(one_way),
        "rtt_us": _stats(np.asarray(rtt)),
        "receiver_cpu": cpu / wall if wall > 0 else None,
        "_raw": (np.asarray(one_way), np.asarray(rtt), cpu, wall),
    }


def _merge(runs: list[dict]) -> dict:
    """One result from several rounds of the same pair: percentiles over all their samples."""
    out = dict(runs[0])
    one_way = np.concatenate([r["_raw"][0] for r in runs])
    rtt = np.concatenate([r["_raw"][1] for r in runs])
    cpu, wall = sum(r["_raw"][2] for r in runs), sum(r["_raw"][3] for r in runs)
    out.update(
        n=int(rtt.size),
        late=sum(r["late"] for r in runs),
        rounds=len(runs),
        one_way_us=_stats(one_way),
        rtt_us=_stats(rtt),
        receiver_cpu=cpu / wall if wall > 0 else None,
    )
    out.pop("_raw")
    return out


def _stats(ns) -> dict:
    us = np.asarray(ns, np.float64) * 1e-3
    if us.size == 0:
        return {}
    p50, p99, p999 = np.percentile(us, [50, 99, 99.9])
    return {"p50": p50, "p99": p99, "p99.9": p999, "max": float(us.max())}


# ---------------------------------------------------------------------- copy cost
def copy_cost(reps: int, run_id: str) -> dict:
    """fisheye_frame: Block.write + Block.read(out=) against two np.copyto of the same bytes."""
    spec = payload_specs()["fisheye_frame"]
    data = _fill(spec)
    w = Block.create(_renamed(spec, "copy"), run_id)
    r = Block.attach(_renamed(spec, "copy"), run_id)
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

    from .manifest import read_manifest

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
        sup.send_signal(signal.SIGTERM)
        try:
            sup.wait(20)
        except subprocess.TimeoutExpired:
            sup.kill()
        for name in list_segments(run_id):
            unlink_segment(name)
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
    import signal

    from .manifest import read_manifest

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
        sup.send_signal(signal.SIGTERM)
        try:
            sup.wait(20)
        except subprocess.TimeoutExpired:
            sup.kill()
        for name in list_segments(run_id):
            unlink_segment(name)
    # rate_hz: valid publications per second, as sampled (a block published faster than the
    # 0.5 ms sampling loop would be undercounted; the pipeline's blocks run at 5-10 Hz)
    return {n: {"samples": len(v), "rate_hz": valid[n] / elapsed, **_stats(v)} for n, v in samples.items()}


# ---------------------------------------------------------------------- report
def _fmt(d: dict, key: str) -> str:
    v = d.get(key)
    return f"{v:.1f}" if isinstance(v, float) else "-"


def render(results: dict) -> str:
    lines = [f"avsn-bench-latency  {results['machine']}", ""]
    lines.append(
        f"{'TRANSPORT':<10}{'PAYLOAD':<16}{'BYTES':>9} {'SCHEDULE':<13}{'WAIT':<9}{'N':>6}"
        f"{'1W_P50':>9}{'1W_P99':>9}{'1W_P999':>9}{'1W_MAX':>9}{'RTT_P50':>9}{'RTT_P99':>9}{'RTT_MAX':>9}{'CPU_B':>7}"
    )
    for r in results["pairs"]:
        sched = r["schedule"] + (f"@{r['rate_hz']:g}" if r["rate_hz"] else "")
        ow, rt = r["one_way_us"], r["rtt_us"]
        cpu = f"{100 * r['receiver_cpu']:.0f}%" if r["receiver_cpu"] is not None else "-"
        lines.append(
            f"{r['transport']:<10}{r['payload']:<16}{r['bytes']:>9} {sched:<13}{r['wait']:<9}{r['n']:>6}"
            f"{_fmt(ow, 'p50'):>9}{_fmt(ow, 'p99'):>9}{_fmt(ow, 'p99.9'):>9}{_fmt(ow, 'max'):>9}"
            f"{_fmt(rt, 'p50'):>9}{_fmt(rt, 'p99'):>9}{_fmt(rt, 'max'):>9}{cpu:>7}"
        )
    lines.append("(microseconds; 1W = one-way capture -> receiver's copy done; CPU_B = receiver CPU / wall)")
    for name, why in results["skipped"].items():
        lines.append(f"skipped {name}: {why}")
    if "copy" in results:
        c = results["copy"]
        lines += [
            "",
            f"copy cost, fisheye_frame ({c['bytes']} B): write + read(out=) {c['write_read_us']:.0f} us, "
            f"write + read (fresh buffer) {c['write_read_fresh_buffer_us']:.0f} us, "
            f"two np.copyto {c['two_copyto_us']:.0f} us -> ratio {c['ratio']:.2f} "
            f"({c['ratio_fresh_buffer']:.2f} with a fresh buffer)",
        ]
    if "detect" in results:
        d = results["detect"]
        lines += [
            "",
            f"supervisor detection (heartbeat {d['heartbeat_s'] * 1e3:.0f} ms): "
            f"dead role max {d['dead_max_ms']:.1f} ms "
            f"({', '.join(f'{x:.1f}' for x in d['dead_ms'])}); hung role max {d['hung_max_ms']:.0f} ms = "
            f"{d['hung_max_periods']:.2f} heartbeat periods ({', '.join(f'{x:.0f}' for x in d['hung_ms'])})",
        ]
    if "pipeline" in results:
        lines += [
            "",
            f"{'BLOCK':<26}{'SAMPLES':>8}{'RATE_HZ':>8}{'P50_US':>10}{'P99_US':>10}{'MAX_US':>10}"
            "  (valid publications; capture_ns -> publish_ns)",
        ]
        for n, s in results["pipeline"].items():
            lines.append(
                f"{n:<26}{s['samples']:>8}{_fmt(s, 'rate_hz'):>8}{_fmt(s, 'p50'):>10}{_fmt(s, 'p99'):>10}"
                f"{_fmt(s, 'max'):>10}"
            )
    if results.get("targets"):
        lines += ["", "targets:"]
        lines += [f"  {t}" for t in results["targets"]]
    return "\n".join(lines)


def markdown(results: dict) -> str:
    """The same figures as :func:`render`, as markdown tables (for docs/benchmarks.md)."""
    lines = [
        f"Machine: {results['machine']}. Command: `{results['command']}`",
        "",
        "| transport | payload | bytes | schedule | wait | n | 1-way p50 | p99 | p99.9 | max "
        "| RTT p50 | p99 | max | receiver CPU |",
        "|---|---|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results["pairs"]:
        sched = r["schedule"] + (f" @ {r['rate_hz']:g} Hz" if r["rate_hz"] else "")
        ow, rt = r["one_way_us"], r["rtt_us"]
        cpu = f"{100 * r['receiver_cpu']:.0f}%" if r["receiver_cpu"] is not None else "-"
        lines.append(
            f"| {r['transport']} | {r['payload']} | {r['bytes']} | {sched} | {r['wait']} | {r['n']} "
            f"| {_fmt(ow, 'p50')} | {_fmt(ow, 'p99')} | {_fmt(ow, 'p99.9')} | {_fmt(ow, 'max')} "
            f"| {_fmt(rt, 'p50')} | {_fmt(rt, 'p99')} | {_fmt(rt, 'max')} | {cpu} |"
        )
    lines.append("")
    lines.append("Times in microseconds.")
    for name, why in results["skipped"].items():
        lines.append(f"Skipped {name}: {why}.")
    text = render(results).split("\n")
    extra = [ln for ln in text if ln.startswith(("copy cost", "supervisor detection"))]
    if extra:
        lines += ["", *[f"- {ln}" for ln in extra]]
    if "pipeline" in results:
        lines += [
            "",
            "| block | valid samples | rate Hz | capture->publish p50 | p99 | max |",
            "|---|---:|---:|---:|---:|---:|",
        ]
        for n, st in results["pipeline"].items():
            lines.append(
                f"| {n} | {st['samples']} | {_fmt(st, 'rate_hz')} | {_fmt(st, 'p50')} | {_fmt(st, 'p99')} "
                f"| {_fmt(st, 'max')} |"
            )
    if results.get("targets"):
        lines += ["", "Targets (computed by the tool from the rows above):", ""]
        lines += [f"- {t}" for t in results["targets"]]
    return "\n".join(lines)


def targets(results: dict) -> list[str]:
    out = []

    def p50(transport, payload, schedule="paced", wait=None):
        for r in results["pairs"]:
            if (r["transport"], r["payload"], r["schedule"]) == (transport, payload, schedule) and (
                wait is None or r["wait"] == wait
            ):
                return r["one_way_us"].get("p50")
        return None

    queue = p50("queue", "r1_observation")
    waits = sorted({r["wait"] for r in results["pairs"] if r["transport"] == "blocks"})
    for wait in waits:
        ours = p50("blocks", "r1_observation", wait=wait)
        iox = p50("iceoryx2", "r1_observation", wait=wait)
        if ours and queue:
            out.append(
                f"r1_observation paced one-way p50 [{wait}]: Queue / blocks = {queue / ours:.1f}x "
                "(target >= 10x)"
            )
        if ours and iox:
            out.append(
                f"r1_observation paced one-way p50 [{wait}]: blocks / iceoryx2 = {ours / iox:.2f}x "
                "(target <= 3x)"
            )
    if "copy" in results:
        out.append(
            f"fisheye_frame write+read / two np.copyto = {results['copy']['ratio']:.2f} (target <= 1.5)"
        )
    if "detect" in results:
        d = results["detect"]
        out.append(f"dead role noticed within {d['dead_max_ms']:.1f} ms (target <= 100 ms)")
        out.append(f"hung role noticed within {d['hung_max_periods']:.2f} heartbeat periods (target <= 3)")
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="avsn-bench-latency", description=__doc__.split("\n\n")[0])
    p.add_argument("--transports", default="blocks,queue,pipe,iceoryx2,zmq")
    p.add_argument("--payloads", default="64B,r1_observation,fisheye_frame,8MiB")
    p.add_argument("--schedules", default="paced,back-to-back")
    p.add_argument("--waits", default="spin", help="comma list for the polling transports: spin,yield,sleep")
    p.add_argument("--rate", type=float, default=500.0, help="paced rate for payloads < 1 MiB (Hz)")
    p.add_argument("--rate-large", type=float, default=50.0, help="paced rate for payloads >= 1 MiB (Hz)")
    p.add_argument("-n", type=int, default=2000, help="pings per run for payloads < 1 MiB")
    p.add_argument("--n-large", type=int, default=200, help="pings per run for payloads >= 1 MiB")
    p.add_argument("--sections", default="pairs,copy,detect", help="pairs,copy,detect,pipeline")
    p.add_argument("--pipeline-config", help="run config for the pipeline section (default graph)")
    p.add_argument("--pipeline-seconds", type=float, default=5.0)
    p.add_argument("--rounds", type=int, default=1, help="repeat every run this often, interleaved")
    p.add_argument("--quick", action="store_true", help="a tenth of the pings (a smoke run)")
    p.add_argument("--json", help="also write the results as JSON to this file ('-' for stdout)")
    p.add_argument("--markdown", help="also write the results as markdown tables to this file")
    p.add_argument("--from-json", help="do not measure: render the results of an earlier --json run")
    args = p.parse_args(argv)
    if args.from_json:
        results = json.loads(Path(args.from_json).read_text())
        print(render(results))
        if args.markdown:
            Path(args.markdown).write_text(markdown(results) + "\n")
        return 0

    specs = payload_specs()
    transports = [t for t in args.transports.split(",") if t]
    payloads = [s for s in args.payloads.split(",") if s]
    sections = set(args.sections.split(","))
    bad = [t for t in transports if t not in ENDS] + [s for s in payloads if s not in specs]
    if bad:
        print(f"avsn-bench-latency: error: unknown transport or payload '{bad[0]}'", file=sys.stderr)
        return 2
    scale = 10 if args.quick else 1
    run_id = f"bench{os.getpid()}"
    results = {
        "machine": f"{platform.machine()} {os.cpu_count()} cpus, Python {platform.python_version()}, "
        f"numpy {np.__version__}, load average {os.getloadavg()[0]:.1f} at start",
        "command": " ".join(["avsn-bench-latency", *(argv if argv is not None else sys.argv[1:])]),
        "pairs": [],
        "skipped": {},
    }
    try:
        if "pairs" in sections:
            todo = []
            for t in transports:
                why = _available(t)
                if why:
                    results["skipped"][t] = why
                    continue
                waits = args.waits.split(",") if t in ("blocks", "iceoryx2") else ["blocking"]
                for size in payloads:
                    for sched in args.schedules.split(","):
                        for wait in waits:
                            todo.append((t, size, sched, wait))
            try:
                from tqdm import tqdm

                todo_iter = tqdm(todo * args.rounds, desc="transport runs", file=sys.stderr)
            except ImportError:
                todo_iter = todo * args.rounds
            # rounds interleave the transports, so that every one of them sees the same mix of
            # machine conditions (this box is shared); samples of all rounds are pooled
            done: dict[tuple, list[dict]] = {key: [] for key in todo}
            for key in todo_iter:
                t, size, sched, wait = key
                spec = specs[size]
                large = spec.payload_bytes >= MiB
                n = max(20, (args.n_large if large else args.n) // scale)
                rate = args.rate_large if large else args.rate
                done[key].append(run_pair(t, size, spec, n, sched, rate, wait, run_id))
            results["pairs"] = [_merge(v) for v in done.values()]
        if "copy" in sections:
            results["copy"] = copy_cost(max(20, 300 // scale), run_id)
        if "detect" in sections:
            results["detect"] = detection(max(2, 10 // scale), heartbeat_s=0.1)
        if "pipeline" in sections:
            results["pipeline"] = pipeline(args.pipeline_config, args.pipeline_seconds)
    finally:
        for name in list_segments(run_id):
            unlink_segment(name)
    results["targets"] = targets(results)
    print(render(results))
    if args.markdown:
        Path(args.markdown).write_text(markdown(results) + "\n")
    if args.json:
        text = json.dumps(results, indent=1)
        if args.json == "-":
            print(text)
        else:
            Path(args.json).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
