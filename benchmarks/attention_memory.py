"""Does the attention model's forward pass leak, or fragment the heap? RSS and live Python memory.

Runs the shipped attention model ``--runs`` times on fresh inputs (as the attention_inference
role does every model period), in four arms, each in its own process: glibc defaults; the
runtime's role settings step by step (``MALLOC_ARENA_MAX=2`` and ``malloc_trim(0)`` every
``--trim-every`` runs; then a fixed ``MALLOC_MMAP_THRESHOLD_``, so that large temporaries are
always mmapped and given back when freed); and ``torch.inference_mode`` on top. Each prints RSS
(VmRSS) and the live Python/numpy memory that tracemalloc sees, every ``--every`` runs. A leak
grows the live memory; fragmentation grows RSS with live memory flat.

    python -m avsn.benchmarks.attention_memory --runs 600
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

ARMS = {
    "glibc defaults": ({}, False, False),
    "arena max 2 + malloc_trim": ({"MALLOC_ARENA_MAX": "2"}, True, False),
    "+ fixed mmap threshold": ({"MALLOC_ARENA_MAX": "2", "MALLOC_MMAP_THRESHOLD_": "131072"}, True, False),
    "the same + inference_mode": (
        {"MALLOC_ARENA_MAX": "2", "MALLOC_MMAP_THRESHOLD_": "131072"},
        True,
        True,
    ),
}


def _child(runs: int, every: int, trim: bool, inference_mode: bool, trim_every: int) -> None:
    import tracemalloc

    import numpy as np
    import torch

    from avsn.perception.heat import load_attention_predictor
    from avsn.runtime import memory

    torch.set_num_threads(1)
    pred = load_attention_predictor()
    cfg = pred.config
    rng = np.random.default_rng(0)
    tracemalloc.start()
    out = []
    for k in range(1, runs + 1):
        rgb = rng.integers(0, 255, (cfg.frames, cfg.frame_px, cfg.frame_px, 3), dtype=np.uint8)
        mask = (rng.random((cfg.frames, cfg.frame_px, cfg.frame_px)) < 0.05).astype(np.uint8)
        if inference_mode:
            with torch.inference_mode():
                pred.predict(rgb, mask)
        else:
            pred.predict(rgb, mask)
        if trim and k % trim_every == 0:
            memory.trim()
        if k % every == 0:
            out.append(
                {
                    "runs": k,
                    "rss_mb": memory.rss_parts_mb()["VmRSS"],
                    "traced_mb": tracemalloc.get_traced_memory()[0] / 2**20,
                }
            )
    print(json.dumps(out))


def main(argv: list[str] | None = None) -> int:
    from avsn.cli_help import HelpParser

    p = HelpParser(prog="python -m avsn.benchmarks.attention_memory", description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=600, help="model runs per arm")
    p.add_argument("--every", type=int, default=100, help="sample every this many runs")
    p.add_argument("--trim-every", type=int, default=25, help="malloc_trim every this many runs")
    p.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        _child(args.runs, args.every, args.child[0] == "1", args.child[1] == "1", args.trim_every)
        return 0
    for name, (env, trim, inf) in ARMS.items():
        cmd = [sys.executable, "-m", "avsn.benchmarks.attention_memory", "--runs", str(args.runs),
               "--every", str(args.every), "--trim-every", str(args.trim_every),
               "--child", str(int(trim)), str(int(inf))]  # fmt: skip
        env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")} | env
        res = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
        rows = json.loads(res.stdout.strip().splitlines()[-1])
        first, last = rows[0], rows[-1]
        rss = " ".join(f"{r['rss_mb']:.1f}" for r in rows)
        live = f"{first['traced_mb']:.2f} -> {last['traced_mb']:.2f}"
        print(f"{name:<28} RSS {rss} MB; live Python {live} MB (runs {first['runs']}..{last['runs']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
