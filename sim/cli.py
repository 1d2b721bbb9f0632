"""``avsn-sim``: look at a world (``view``), measure throughput (``bench``), list worlds."""

from __future__ import annotations

import logging
import sys

from avsn.cli_help import HelpParser
from avsn.config import ConfigError

log = logging.getLogger("avsn.sim")


def _view(args) -> int:
    from avsn.sim.simulator import Simulator
    from avsn.sim.view import face_nearest_pedestrian, render_view

    with Simulator(args.world, windows=()) as sim:
        sim.reset(args.seed)
        for _ in range(args.steps):
            sim.step(0.0, 0.0)
        if args.face_pedestrian:
            face_nearest_pedestrian(sim)
        out = render_view(sim, args.out)
    log.info("wrote %s", out)
    return 0


def _bench(args) -> int:
    from avsn.sim.bench import run_bench

    run_bench(args.world, args.steps, args.frames, args.renderer, args.seed, args.window_px, args.face_scales)
    return 0


def _list(_args) -> int:
    from avsn.sim.layout import WORLD_NAMES, load_world

    for name in WORLD_NAMES:
        w = load_world(name)
        n = sum(g.count for g in w.obstacles)
        size = f"{w.size_m[0]:.0f} x {w.size_m[1]:.0f} m"
        print(f"{name:13s} {size}, {n} obstacles, {w.pedestrians.count} pedestrians")
    return 0


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s [sim] %(levelname)s %(message)s")
    parser = HelpParser(prog="avsn-sim", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    v = sub.add_parser("view", help="top-down map + fisheye frame of a world, to PNG")
    v.add_argument("--world", default="inspection", help="inspection, construction, island or a YAML path")
    v.add_argument("--seed", type=int, default=0)
    v.add_argument(
        "--steps", type=int, default=0, help="let the pedestrians walk this many control steps first"
    )
    v.add_argument("--out", default="sim_view.png")
    v.add_argument(
        "--no-face-pedestrian",
        dest="face_pedestrian",
        action="store_false",
        help="keep the rover's spawn heading",
    )
    v.set_defaults(func=_view)
    b = sub.add_parser("bench", help="steps/s of the sensor-level fast path, fisheye fps, peak RSS")
    from avsn.sim.bench import add_arguments

    add_arguments(b)
    b.set_defaults(func=_bench)
    sub.add_parser("list", help="the built-in worlds").set_defaults(func=_list)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, FileNotFoundError) as e:
        log.error("%s", e)
        return 2


if __name__ == "__main__":
    sys.exit(main())
