"""Throughput of the simulator: ``python -m avsn.sim.bench`` or ``avsn-sim bench``.

Measures, in one process on one core:
- physics only: rover + pedestrians + LiDAR (no rendering),
- the sensor-level fast path: the same plus two pinhole windows (the center
  one and a selected one, as the agent uses them), at ``--window-px``,
- the full 640 x 640 fisheye frame (five cube faces + remap) per step,
and the peak resident memory. Every rate is given twice: per wall-clock second
and per CPU second of this process (``time.process_time``); on a shared machine
the CPU-second rate is the one that does not depend on the other tenants.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import time

import numpy as np
from tqdm import tqdm

from avsn.sim.config import CameraConfig, SimConfig
from avsn.sim.simulator import Simulator

SPEEDS = (-0.5, 0.0, 0.2, 0.35, 0.7)


def _timed(fn, n: int, label: str) -> tuple[float, float]:
    """(per wall second, per CPU second) rate of ``n`` calls of ``fn(k)``."""
    w0, c0 = time.perf_counter(), time.process_time()
    for k in tqdm(range(n), desc=label, leave=False):
        fn(k)
    return n / (time.perf_counter() - w0), n / max(time.process_time() - c0, 1e-9)


def out_scales(cam: CameraConfig) -> str:
    return f"front x{cam.fisheye_front_scale}, sides x{cam.fisheye_side_scale}"


def run_bench(
    world: str,
    steps: int,
    frames: int,
    renderer: str = "tiny",
    seed: int = 0,
    window_px: int = 96,
    face_scales: tuple[float, float] | None = None,
) -> dict:
    cam = dataclasses.replace(CameraConfig(), renderer=renderer)
    if face_scales is not None:
        cam = dataclasses.replace(cam, fisheye_front_scale=face_scales[0], fisheye_side_scale=face_scales[1])
    t0 = time.perf_counter()
    sim = Simulator(world, SimConfig(camera=cam), windows=(), window_size_px=window_px)
    sim.reset(seed)
    build_s = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    cmd = {"v": 0.35, "w": 0.0, "sel": 2}

    def drive(k: int, windows: bool = False, fisheye: bool = False) -> None:
        if k % 10 == 0:
            cmd.update(
                v=SPEEDS[int(rng.integers(5))], w=float(rng.uniform(-1.5, 1.5)), sel=int(rng.integers(5))
            )
        sim.step(cmd["v"], cmd["w"], windows=(2, cmd["sel"]) if windows else (), fisheye=fisheye)

    physics = _timed(drive, steps, "physics+peds+lidar")
    fast = _timed(lambda k: drive(k, windows=True), steps, f"fast path (2 windows {window_px} px)")
    fisheye = _timed(lambda k: drive(k, fisheye=True), frames, "full fisheye")
    sim.close()
    out = dict(
        world=world,
        renderer=renderer,
        window_px=window_px,
        face_scales=(cam.fisheye_front_scale, cam.fisheye_side_scale),
        build_s=build_s,
        physics_steps_per_s=physics,
        fast_path_steps_per_s=fast,
        fisheye_steps_per_s=fisheye,
        peak_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        loadavg_1min=os.getloadavg()[0],
    )
    print(
        f"{world} ({renderer}, windows {window_px} px, fisheye faces {out_scales(cam)}), "
        f"build {build_s:.2f} s, load average {out['loadavg_1min']:.1f}\n"
        f"  physics+peds+lidar   {physics[0]:7.1f} steps/s wall  {physics[1]:7.1f} steps/CPU-s\n"
        f"  fast path, 2 windows {fast[0]:7.1f} steps/s wall  {fast[1]:7.1f} steps/CPU-s\n"
        f"  full fisheye         {fisheye[0]:7.1f} steps/s wall  {fisheye[1]:7.1f} steps/CPU-s\n"
        f"  peak RSS {out['peak_rss_mb']:.0f} MB"
    )
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--world", default="inspection")
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--renderer", choices=("tiny", "egl"), default="tiny")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--window-px", type=int, default=96, help="fast-path window size (agent: 96, contract: 160)"
    )
    parser.add_argument(
        "--face-scales",
        type=float,
        nargs=2,
        default=None,
        metavar=("FRONT", "SIDE"),
        help="fisheye cube-face scales",
    )


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_arguments(parser)
    a = parser.parse_args(argv)
    run_bench(a.world, a.steps, a.frames, a.renderer, a.seed, a.window_px, a.face_scales)


if __name__ == "__main__":
    main()
