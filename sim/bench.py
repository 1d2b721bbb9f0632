"""Throughput of the simulator: ``python -m avsn.sim.bench`` or ``avsn-sim bench``.

Measures, in one process on one core:
- the sensor-level fast-path step (rover + pedestrians + LiDAR + two 160 x 160
  windows, the center and a selected one, as the agent uses them),
- the same step without rendering (physics + pedestrians + LiDAR only),
- the full 640 x 640 fisheye frame (five cube faces + remap),
and the peak resident memory.
"""

from __future__ import annotations

import argparse
import dataclasses
import resource
import time

import numpy as np
from avsn.sim.config import CameraConfig, SimConfig
from avsn.sim.simulator import Simulator
from tqdm import tqdm


def _drive(sim: Simulator, steps: int, windows, label: str) -> float:
    rng = np.random.default_rng(0)
    speeds = (-0.5, 0.0, 0.2, 0.35, 0.7)
    t0 = time.perf_counter()
    for k in tqdm(range(steps), desc=label, leave=False):
        if k % 10 == 0:
            cmd = (speeds[int(rng.integers(5))], float(rng.uniform(-1.5, 1.5)))
            sel = int(rng.integers(5))
        sim.step(*cmd, panned=False, windows=(2, sel) if windows else ())
    return steps / (time.perf_counter() - t0)


def run_bench(world: str, steps: int, frames: int, renderer: str = "tiny", seed: int = 0) -> dict:
    cfg = SimConfig(camera=dataclasses.replace(CameraConfig(), renderer=renderer))
    t0 = time.perf_counter()
    sim = Simulator(world, cfg, windows=())
    sim.reset(seed)
    build_s = time.perf_counter() - t0
    no_render = _drive(sim, steps, False, "physics+peds+lidar")
    fast = _drive(sim, steps, True, "fast path (2 windows)")
    t0 = time.perf_counter()
    for _ in tqdm(range(frames), desc="fisheye", leave=False):
        sim.step(0.35, 0.3, windows=(), fisheye=True)
    fisheye_fps = frames / (time.perf_counter() - t0)
    sim.close()
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out = dict(
        world=world,
        renderer=renderer,
        build_s=build_s,
        physics_steps_per_s=no_render,
        fast_path_steps_per_s=fast,
        fisheye_steps_per_s=fisheye_fps,
        peak_rss_mb=rss_mb,
    )
    print(
        f"{world:12s} {renderer:4s} build {build_s:5.2f} s | physics+peds+lidar {no_render:7.1f} steps/s | "
        f"fast path (2 windows 160x160) {fast:6.1f} steps/s | full fisheye {fisheye_fps:5.1f} steps/s | "
        f"peak RSS {rss_mb:5.0f} MB"
    )
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--world", default="inspection")
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--renderer", choices=("tiny", "egl"), default="tiny")
    parser.add_argument("--seed", type=int, default=0)
    a = parser.parse_args(argv)
    run_bench(a.world, a.steps, a.frames, a.renderer, a.seed)


if __name__ == "__main__":
    main()
