"""Perception and environment speed (issue targets; docs/benchmarks.md "Perception and environment").

``python -m avsn.envs.perception_bench`` measures, on one core (OpenCV and BLAS single-threaded):

- per-frame perception + fusion of the selected window from a rendered fisheye frame: rectify
  (rgb bilinear, depth and person mask nearest), ``sim`` detector, ``sim`` depth, Sobel, fuse
  (target: under 5 ms);
- rectifying all five windows (rgb alone, and rgb + depth + mask) (target: under 3 ms);
- the in-process environment's steps per second with the fast camera path and no heat model
  (target: at least 100), beside the simulator alone stepping with the same window render (the
  baseline, same run), and the fisheye path.

Timings are medians (and p90) over many repetitions of the same real frames; environment rates are
per wall-clock second and, in brackets, per CPU second of this process.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2
import numpy as np
from tqdm import tqdm


def _times_ms(fn, n: int) -> dict[str, float]:
    fn()  # warm
    t = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        fn()
        t[i] = time.perf_counter() - t0
    return {"p50_ms": float(np.median(t) * 1e3), "p90_ms": float(np.percentile(t, 90) * 1e3)}


def bench_frames(world: str, n: int, cache_dir: str | None) -> dict:
    from avsn.perception.lut_bank import LutBank
    from avsn.perception.pipeline import Perception, rectified_view
    from avsn.sim.simulator import Simulator

    with Simulator(world, windows=(), fisheye=True) as sim:
        sim.reset(seed=0)
        frames = [sim.step(0.35, 0.3).frame.fisheye for _ in range(8)]
    bank = LutBank(cache_dir=cache_dir)
    perception = Perception("sim", "sim")
    k = [0]

    def frame():
        k[0] += 1
        return frames[k[0] % len(frames)]

    def one_window():
        fe = frame()
        w = k[0] % 5
        perception.perceive(rectified_view(bank, fe.rgb, fe.depth_m, fe.person_id, w), w)

    def five_rgb():
        fe = frame()
        for w in range(5):
            bank.rectify_rgb(fe.rgb, w)

    def five_all():
        fe = frame()
        for w in range(5):
            rectified_view(bank, fe.rgb, fe.depth_m, fe.person_id, w)

    view = rectified_view(bank, frames[0].rgb, frames[0].depth_m, frames[0].person_id, 2)
    return {
        "perception_fusion_one_window": _times_ms(one_window, n),
        "fusion_only_from_window": _times_ms(lambda: perception.perceive(view, 2), n),
        "rectify_five_windows_rgb": _times_ms(five_rgb, n),
        "rectify_five_windows_rgb_depth_mask": _times_ms(five_all, n),
    }


def bench_env(world: str, steps: int, camera: str, **options) -> dict:
    from avsn.envs.env import AVSNEnv

    env = AVSNEnv(world, camera=camera, **options)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    actions = rng.integers(0, 180, steps)
    w0, c0 = time.perf_counter(), time.process_time()
    for a in tqdm(actions, desc=f"env {camera}", unit="step", leave=False):
        _, _, _, trunc, _ = env.step(int(a))
        if trunc:
            env.reset()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    env.close()
    return {"steps": steps, "steps_per_s": steps / wall, "steps_per_cpu_s": steps / cpu}


def bench_sim_baseline(world: str, steps: int, window_px: int = 96) -> dict:
    """The simulator alone, rendering one window per step like the fast path (no perception)."""
    from avsn import action_codec as codec
    from avsn.sim.simulator import Simulator

    rng = np.random.default_rng(0)
    with Simulator(world, windows=(2,), window_size_px=window_px) as sim:
        sim.reset(seed=0)
        w = 2
        w0, c0 = time.perf_counter(), time.process_time()
        for a in tqdm(rng.integers(0, 180, steps), desc="sim alone", unit="step", leave=False):
            act = codec.decode(int(a))
            w = codec.apply_pan(w, act.pan_i)
            sim.step(act.linear_mps, act.angular_radps, panned=False, windows=(w,))
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    return {"steps": steps, "steps_per_s": steps / wall, "steps_per_cpu_s": steps / cpu}


def torch_threads_one() -> None:
    """One core, like every other figure here (torch would otherwise take both)."""
    import torch

    torch.set_num_threads(1)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m avsn.envs.perception_bench", description=__doc__.split("\n")[0]
    )
    p.add_argument("--world", default="inspection")
    p.add_argument("--frames", type=int, default=500, help="repetitions of each per-frame timing")
    p.add_argument("--steps", type=int, default=1000, help="environment steps (fast path and baseline)")
    p.add_argument("--fisheye-steps", type=int, default=100, help="environment steps on the fisheye path")
    p.add_argument(
        "--heat-steps", type=int, default=300, help="fast-path steps with heat='attention' (0: skip)"
    )
    p.add_argument("--lut-cache-dir", default=None)
    p.add_argument("--json", help="also write the figures here")
    args = p.parse_args(argv)
    cv2.setNumThreads(1)
    out = {"world": args.world, "load_avg": os.getloadavg()[0]}
    out["frame"] = bench_frames(args.world, args.frames, args.lut_cache_dir)
    out["sim_alone_1_window_96px"] = bench_sim_baseline(args.world, args.steps)
    out["env_fast"] = bench_env(args.world, args.steps, "fast")
    if args.fisheye_steps:
        out["env_fisheye"] = bench_env(args.world, args.fisheye_steps, "fisheye")
    if args.heat_steps:
        torch_threads_one()
        out["env_fast_learned"] = bench_env(args.world, args.heat_steps, "fast", detector="learned")
        out["env_fast_attention"] = bench_env(args.world, args.heat_steps, "fast", heat="attention")
    out["load_avg_end"] = os.getloadavg()[0]
    f = out["frame"]
    print(f"world {args.world}, one core, load average {out['load_avg']:.1f} -> {out['load_avg_end']:.1f}")
    print(f"{'per frame':<52}{'p50 ms':>9}{'p90 ms':>9}   target")
    rows = [
        ("perception + fusion, selected window (rectify..fuse)", f["perception_fusion_one_window"], "< 5 ms"),
        ("  of which detect + depth + Sobel + fuse", f["fusion_only_from_window"], ""),
        ("rectify all five windows, rgb", f["rectify_five_windows_rgb"], "< 3 ms"),
        ("rectify all five windows, rgb + depth + mask", f["rectify_five_windows_rgb_depth_mask"], ""),
    ]
    for name, t, target in rows:
        print(f"{name:<52}{t['p50_ms']:>9.3f}{t['p90_ms']:>9.3f}   {target}")
    print(f"{'environment':<52}{'steps/s':>9}{'(CPU s)':>9}")
    for name, key in (("simulator alone, 1 window 96 px (baseline)", "sim_alone_1_window_96px"),
                      ("env, fast camera path, heat none", "env_fast"),
                      ("env, fisheye camera path, heat none", "env_fisheye"),
                      ("env, fast path, learned detector, heat none", "env_fast_learned"),
                      ("env, fast path, heat attention at 5 Hz", "env_fast_attention")):  # fmt: skip
        if key in out:
            r = out[key]
            print(f"{name:<52}{r['steps_per_s']:>9.1f}{r['steps_per_cpu_s']:>9.1f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
