"""Cost of each attention-model preset: parameters, forward FLOPs and one-core batch-1 latency.

    python -m avsn.perception.attention.bench                  # every preset, prints a table
    python -m avsn.perception.attention.bench --presets cpu --runs 50 --json docs/bench_attention.json

Latency is wall time of one heatmap (``HeatmapPredictor.predict`` on uint8 inputs, so it includes
the input normalization) with ``torch.set_num_threads(1)``, after warm-up runs; the figures are
median and 90th percentile over ``--runs``; the frame encoders (all T frames) and the
self-attention block are also timed alone (medians). The machine is shared, so a reference matmul's speed is
measured in the same run and printed beside them.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

from avsn.timing import timed_runs

from .inference import HeatmapPredictor
from .net import AttentionNet, count_parameters, estimate_flops, make_config, presets


def reference_gflops(n: int = 512, repeats: int = 20) -> float:
    a, b = torch.randn(n, n), torch.randn(n, n)
    a @ b
    t = time.perf_counter()
    for _ in range(repeats):
        a @ b
    return 2 * n**3 * repeats / (time.perf_counter() - t) / 1e9


def latency_ms(predictor: HeatmapPredictor, runs: int, warmup: int = 3) -> list[float]:
    cfg = predictor.config
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (cfg.frames, cfg.frame_px, cfg.frame_px, 3), dtype=np.uint8)
    mask = np.zeros((cfg.frames, cfg.frame_px, cfg.frame_px), np.uint8)
    mask[:, 100:180, 140:170] = 1
    return [1000 * s for s in timed_runs(lambda: predictor.predict(rgb, mask), runs, warmup)]


def median_ms(fn, runs: int, warmup: int = 2) -> float:
    return 1000 * float(np.median(timed_runs(fn, runs, warmup)))


@torch.no_grad()
def parts_ms(model: AttentionNet, runs: int) -> dict[str, float]:
    """Median ms of the two frame encoders over the T frames, and of the self-attention block on
    the T*R*R tokens (its cost grows with the square of the tokens: every score is one exp)."""
    cfg = model.cfg
    rgb = torch.rand(cfg.frames, 3, cfg.frame_px, cfg.frame_px)
    mask = (torch.rand(cfg.frames, 1, cfg.frame_px, cfg.frame_px) < 0.05).float()
    tokens = torch.randn(1, cfg.tokens, cfg.dim)
    return {
        "encoders_ms": round(median_ms(lambda: (model.rgb_enc(rgb), model.mask_enc(mask)), runs), 1),
        "attention_block_ms": round(median_ms(lambda: model.block(tokens), runs), 1),
    }


def bench_preset(name: str, runs: int) -> dict:
    torch.manual_seed(0)
    cfg = make_config(name)
    model = AttentionNet(cfg).eval()
    times = latency_ms(HeatmapPredictor(model, name), runs, warmup=1 if name == "paper" else 3)
    parts = parts_ms(model, max(runs // 3, 2))
    return {
        "preset": name,
        "bottleneck_px": cfg.bottleneck_px,
        "tokens": cfg.tokens,
        "dim": cfg.dim,
        "parameters": count_parameters(model),
        "gflops": round(estimate_flops(model) / 1e9, 3),
        "runs": runs,
        "latency_ms_median": round(float(np.median(times)), 1),
        "latency_ms_p90": round(float(np.percentile(times, 90)), 1),
        "latency_ms_min": round(float(np.min(times)), 1),
        **parts,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m avsn.perception.attention.bench", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("--presets", nargs="+", default=[n for n in presets() if n != "tiny"])
    p.add_argument("--runs", type=int, default=30, help="timed runs per preset (paper: a fifth of them)")
    p.add_argument("--json", help="also write the figures here")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    ref = reference_gflops()
    rows = [bench_preset(n, max(args.runs // 5, 2) if n == "paper" else args.runs) for n in args.presets]
    ref_after = reference_gflops()
    print(f"reference 512x512 matmul on 1 thread: {ref:.1f} GFLOP/s before, {ref_after:.1f} after")
    print(
        "| preset | bottleneck | tokens | D | parameters | GFLOPs | latency median (ms) | p90 (ms) "
        "| of which encoders (ms) | attention block (ms) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['preset']} | {r['bottleneck_px']}x{r['bottleneck_px']} | {r['tokens']} | {r['dim']} | "
            f"{r['parameters']:,} | {r['gflops']} | {r['latency_ms_median']} | {r['latency_ms_p90']} "
            f"| {r['encoders_ms']} | {r['attention_block_ms']} |"
        )
    if args.json:
        out = {
            "torch": torch.__version__,
            "machine": platform.processor() or platform.machine(),
            "threads": 1,
            "batch": 1,
            "reference_matmul_gflops": [round(ref, 1), round(ref_after, 1)],
            "presets": rows,
        }
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
