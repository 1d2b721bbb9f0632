"""What one cross-core copy costs: the floor under every copy-out transport on this machine.

A writer process pinned to CPU 0 publishes ``r1_observation`` every 2 ms; a reader pinned to CPU 1
spins on the publish count, then reads the block twice in a row. The first read copies memory that
the other core has just written (each 64-byte line travels from the writer's cache); the second
copies the same bytes from its own cache. The difference is the price of moving the payload
between cores, which no transport that hands the reader its own copy can avoid.

    python -m avsn.benchmarks.xcore [--frames 2000]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import time

import numpy as np

from avsn.runtime.block import Block
from avsn.runtime.layout import load_layout

BLOCK = "r1_observation"


def _writer(run_id: str, frames: int, period_s: float) -> None:
    os.sched_setaffinity(0, {0})
    spec = load_layout().blocks[BLOCK]
    w = Block.attach(spec, run_id)
    data = {n: np.zeros(f.shape, f.dtype) for n, f in spec.fields.items()}
    for k in range(frames):
        time.sleep(period_s)
        data["fused_image"][...] = k % 251
        w.write(data, capture_ns=time.monotonic_ns(), frame_id=k)
    w.close()


def measure(frames: int = 2000, period_s: float = 0.002) -> dict[str, float]:
    """Medians in microseconds: cold read, warm read, one-way latency (capture -> cold read done)."""
    if os.cpu_count() < 2:
        raise RuntimeError("needs two CPUs")
    spec = load_layout().blocks[BLOCK]
    run_id = f"xcore{os.getpid()}"
    owner = Block.create(spec, run_id)
    reader = Block.attach(spec, run_id)
    old_affinity = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {1})
    proc = mp.get_context("spawn").Process(target=_writer, args=(run_id, frames, period_s))
    cold, warm, one_way = [], [], []
    try:
        proc.start()
        seen = 0
        while seen < frames and (proc.is_alive() or reader.publish_count > seen):
            count = reader.publish_count
            if count == seen:
                continue
            seen = count
            t0 = time.perf_counter_ns()
            snap = reader.read()
            t1 = time.perf_counter_ns()
            reader.read(out=None)
            t2 = time.perf_counter_ns()
            one_way.append((time.monotonic_ns() - snap.capture_ns) * 1e-3)
            cold.append((t1 - t0) * 1e-3)
            warm.append((t2 - t1) * 1e-3)
        proc.join()
    finally:
        os.sched_setaffinity(0, old_affinity)
        reader.close()
        owner.close()
        owner.unlink()
    return {
        "bytes": float(spec.slot_size),
        "cold_read_us": float(np.median(cold)),
        "warm_read_us": float(np.median(warm)),
        "one_way_us": float(np.median(one_way)),
        "frames": float(len(cold)),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m avsn.benchmarks.xcore", description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=2000)
    args = ap.parse_args(argv)
    r = measure(args.frames)
    print(
        f"{BLOCK} slot {r['bytes']:.0f} B over {r['frames']:.0f} frames (medians): read of a slot the other "
        f"core just wrote {r['cold_read_us']:.1f} us, the same read again {r['warm_read_us']:.1f} us, "
        f"one-way capture -> copy done {r['one_way_us']:.1f} us"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
