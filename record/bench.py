"""Benchmarks of issue 13: what recording and the web view cost the pipeline, and replay speed.

``python -m avsn.record.bench`` runs the default AVSN pipeline (run_avsn.yaml) several times,
alternating the arms (A B A B ...) so that a change in the machine's load hits both alike:

* ``record``: realtime, without and with ``--record`` (every default block): the pipeline's frame
  rate (r1_action publishes per second) and capture -> r1_action latency p50/p99 (the r1_action
  header's publish_ns - capture_ns), and the same in lockstep (frames per second);
* ``web``: realtime with ``--web`` and one viewer (a WebSocket client that reads every update):
  the web role's CPU (its process's utime+stime over the window, % of one core), and the frame rate;
* ``replay``: a lockstep recording of N frames, then ``avsn-replay --clock lockstep``: frames/s.

Prints a table and writes JSON (``--out``). Figures in docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from avsn.runtime import manifest as mf
from avsn.runtime.layout import layout_from_dict

from .blocks_io import BlockError, Poller, attach, publish_count, read_latest

CLI = [sys.executable, "-m", "avsn.runtime.cli", "supervisor", "start", "--no-live"]
REPLAY = "import sys; from avsn.record.cli import replay_main; sys.exit(replay_main())"


def _wait_manifest(run_id: str, proc: subprocess.Popen, timeout_s: float = 60.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"the run {run_id} exited with {proc.returncode}")
        try:
            return mf.read_manifest(run_id)
        except mf.ManifestError:
            time.sleep(0.1)
    raise RuntimeError(f"no manifest for {run_id}")


def _attach(m: dict, block: str, timeout_s: float = 30.0):
    spec = layout_from_dict(m["layout"]).blocks[block]
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return attach(spec, m["run_id"])
        except BlockError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.05)


def _cpu_s(pid: int) -> float:
    """utime + stime of a process, s (nan once it is gone: a restarted role)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            parts = f.read().rsplit(")", 1)[1].split()
    except FileNotFoundError:
        return float("nan")
    return (int(parts[11]) + int(parts[12])) / os.sysconf("SC_CLK_TCK")


def _viewer(port: int, stop: threading.Event, counter: list) -> None:
    import aiohttp

    async def main():
        async with aiohttp.ClientSession() as s:
            for _ in range(100):
                try:
                    ws = await s.ws_connect(f"http://127.0.0.1:{port}/ws", max_msg_size=1 << 24)
                    break
                except aiohttp.ClientError:
                    await asyncio.sleep(0.2)
            while not stop.is_set():
                try:
                    await ws.receive(timeout=0.5)
                    counter[0] += 1
                except asyncio.TimeoutError:
                    pass
            await ws.close()

    asyncio.run(main())


def measure_run(tag: str, extra: list[str], warmup_s: float, window_s: float, clock: str = "realtime",
                web_port: int | None = None) -> dict:  # fmt: skip
    """Start the default pipeline, wait until rl answers, then measure for ``window_s``."""
    run_id = f"bench{tag}{os.getpid() % 10000}{int(time.time()) % 100000}"
    proc = subprocess.Popen([*CLI, "--run-id", run_id, "--clock", clock, *extra],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    stop = threading.Event()
    viewed = [0]
    try:
        m = _wait_manifest(run_id, proc)
        poller = Poller(_attach(m, "r1_action"))
        deadline = time.monotonic() + 180
        while publish_count(poller.block) < 3 and time.monotonic() < deadline:
            time.sleep(0.05)
        viewer = None
        if web_port is not None:
            viewer = threading.Thread(target=_viewer, args=(web_port, stop, viewed), daemon=True)
            viewer.start()
        time.sleep(warmup_s)
        pids = {r["name"]: r for r in mf.read_manifest(run_id)["roles"]}
        control = _attach(m, "control")
        role_pids = read_latest(control).fields["role_pid"]
        role_pid = {n: int(role_pids[r["index"]]) for n, r in pids.items()}
        cpu0 = {n: _cpu_s(p) for n, p in role_pid.items() if p}
        camera = _attach(m, "camera_raw")
        lat, answered, t0 = [], set(), time.monotonic()
        c0, v0 = publish_count(camera), viewed[0]
        while time.monotonic() - t0 < window_s:
            s = poller.poll()
            if s is not None and int(s.fields["stop_reason"]) == 0:  # an answer to a fresh observation
                lat.append((s.publish_ns - s.capture_ns) * 1e-6)
                answered.add(s.frame_id)
            time.sleep(0.0005)
        dt = time.monotonic() - t0
        sim_frames = publish_count(camera) - c0
        camera.close()
        cpu = {n: (_cpu_s(p) - cpu0[n]) / dt * 100 for n, p in role_pid.items() if n in cpu0}
        restarts = read_latest(control).fields["role_restarts"]
        restarts = {n: int(restarts[r["index"]]) for n, r in pids.items()}
        control.close()
        poller.close()
        return {
            "tag": tag, "restarts": restarts, "clock": clock, "sim_frames_per_s": sim_frames / dt,
            "answered_per_s": len(answered) / dt,
            "latency_p50_ms": float(np.percentile(lat, 50)) if lat else None,
            "latency_p99_ms": float(np.percentile(lat, 99)) if lat else None,
            "cpu_percent": cpu, "viewer_updates_per_s": (viewed[0] - v0) / dt, "window_s": dt,
        }  # fmt: skip
    finally:
        stop.set()
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()


def _answer_rate(run_id: str, proc: subprocess.Popen, frames: int) -> float:
    """r1_action answers per second from the first answer to the ``frames``-th (lockstep)."""
    m = _wait_manifest(run_id, proc)
    action = _attach(m, "r1_action")
    first = None
    try:
        while publish_count(action) < frames:
            if first is None and publish_count(action):
                first = (publish_count(action), time.monotonic())
            if proc.poll() is not None:
                raise RuntimeError(
                    f"{run_id} exited with {proc.returncode} after {publish_count(action)} frames"
                )
            time.sleep(0.0005)
        return (publish_count(action) - first[0]) / (time.monotonic() - first[1])
    finally:
        action.close()


def replay_speed(frames: int, tmp: Path) -> dict:
    """Frames/s of a lockstep run of ``frames`` frames (recorded) and of its lockstep replay."""
    path = tmp / "lockstep.mcap"
    run_id = f"benchls{os.getpid() % 10000}"
    proc = subprocess.Popen([*CLI, "--run-id", run_id, "--clock", "lockstep", "--set",
                             f"lockstep_tick_limit={frames}", "--record", str(path)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        original = _answer_rate(run_id, proc, frames)
    finally:
        time.sleep(1.0)  # the recorder's last poll
        proc.terminate()
        proc.wait(timeout=60)
    replay_id = run_id + "r"
    replay = [
        sys.executable,
        "-c",
        REPLAY,
        str(path),
        "--clock",
        "lockstep",
        "--no-live",
        "--run-id",
        replay_id,
    ]
    rproc = subprocess.Popen(replay, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        replay = _answer_rate(replay_id, rproc, frames)
    finally:
        rproc.wait(timeout=120)
    return {"frames": frames, "original_frames_per_s": original, "replay_frames_per_s": replay,
            "replay_exit": rproc.returncode}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m avsn.record.bench", description=__doc__.split("\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)  # fmt: skip
    p.add_argument("--what", choices=["record", "web", "replay", "all"], default="all")
    p.add_argument("--repeats", type=int, default=2, help="A/B pairs per comparison")
    p.add_argument("--warmup", type=float, default=5.0, help="s after rl's first answers")
    p.add_argument("--window", type=float, default=20.0, help="s measured per run")
    p.add_argument("--frames", type=int, default=60, help="lockstep frames for the replay comparison")
    p.add_argument("--out", default=None, help="JSON results")
    args = p.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="avsn-record-bench-"))
    os.environ.setdefault("AVSN_RUN_DIR", str(tmp / "runs"))
    results = []
    for k in range(args.repeats):
        if args.what in ("record", "all"):
            for clock in ("realtime", "lockstep"):
                rec = ["--record", str(tmp / f"r{k}{clock}.mcap")]
                for tag, extra in (("base", []), ("record", rec)):
                    r = measure_run(tag, extra, args.warmup, args.window, clock)
                    results.append(r)
                    print(json.dumps(r), flush=True)
        if args.what in ("web", "all"):
            port = 18000 + os.getpid() % 1000
            for tag, extra, wp in (("base", [], None), ("web", ["--web", f"127.0.0.1:{port}"], port)):
                r = measure_run(tag + "_w", extra, args.warmup, args.window, "realtime", wp)
                results.append(r)
                print(json.dumps(r), flush=True)
    if args.what in ("replay", "all"):
        r = replay_speed(args.frames, tmp)
        results.append(r)
        print(json.dumps(r), flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
