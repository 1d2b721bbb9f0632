"""The same evaluation grid through the local backend and a local Ray: wall times and their ratio.

    python -m avsn.evaluation.bench_backends --minutes 10 --workers 2        # 4 units of 10 sim min

Each backend runs the whole grid into its own fresh run folder (Ray's time includes starting the
local Ray with ``--workers`` CPUs, as ``avsn-eval run --backend ray`` does); with ``--rounds`` > 1
the order alternates, so drifting load from other jobs falls on both. It then checks that the two
folders hold the same record files byte for byte. Prints one JSON line per run and a summary.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import tempfile
import time
from pathlib import Path

from .backends.local import LocalBackend
from .conditions import CONDITIONS, WORLDS
from .runner import EvalSettings, run

log = logging.getLogger("avsn.evaluation.bench_backends")


def _records(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((out / "units").glob("*.npz"))}


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s [bench] %(levelname)s %(message)s")
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument(
        "--conditions", nargs="+", default=["Nav2 (forward)", "Nav2 (w/reverse)"], choices=CONDITIONS
    )
    ap.add_argument("--worlds", nargs="+", default=["island"], choices=WORLDS)
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="sim minutes per run")
    ap.add_argument("--segment-minutes", type=float, default=5.0, help="sim minutes per unit")
    ap.add_argument("--source", choices=("env", "sim"), default="env")
    ap.add_argument("--workers", type=int, default=2, help="local processes, and the local Ray's CPUs")
    ap.add_argument("--rounds", type=int, default=1, help="runs per backend, alternating the order")
    ap.add_argument("--out", default=None, help="folder for the run folders (default: a temporary one)")
    ap.add_argument("--json", default=None, help="also write the figures to this file")
    args = ap.parse_args(argv)
    from .backends.ray_backend import RayBackend  # needs the ray extra

    base = Path(args.out or tempfile.mkdtemp(prefix="avsn-bench-backends-"))
    runs = []
    for r in range(args.rounds):
        order = ("local", "ray") if r % 2 == 0 else ("ray", "local")
        for name in order:
            out = base / f"round{r}_{name}"
            settings = EvalSettings(
                str(out), tuple(args.conditions), tuple(args.worlds), args.minutes, tuple(args.seeds),
                segment_minutes=args.segment_minutes, workers=args.workers, source=args.source,
            )  # fmt: skip
            backend = LocalBackend(args.workers) if name == "local" else RayBackend(num_cpus=args.workers)
            load_before = os.getloadavg()[0]
            t0 = time.perf_counter()
            results = run(settings, backend=backend)
            wall = time.perf_counter() - t0
            load_after = os.getloadavg()[0]
            row = {"round": r, "backend": name, "wall_s": round(wall, 2), "units": len(results),
                   "load_before": round(load_before, 2), "load_after": round(load_after, 2)}  # fmt: skip
            print(json.dumps(row), flush=True)
            runs.append(row)
    mean = {b: sum(x["wall_s"] for x in runs if x["backend"] == b) / args.rounds for b in ("local", "ray")}
    identical = all(
        _records(base / f"round{r}_local") == _records(base / f"round{r}_ray") for r in range(args.rounds)
    )
    summary = {
        "grid": {
            k: getattr(args, k)
            for k in ("conditions", "worlds", "seeds", "minutes", "segment_minutes", "source", "workers")
        },
        "units": runs[0]["units"],
        "local_wall_s": round(mean["local"], 2),
        "ray_wall_s": round(mean["ray"], 2),
        "ray_over_local": round(mean["ray"] / mean["local"], 3),
        "records_identical": identical,
        "runs": runs,
    }
    print(
        f"local {mean['local']:.1f} s, ray {mean['ray']:.1f} s (incl. starting Ray), "
        f"ray/local = {summary['ray_over_local']:.3f}; records identical: {identical}"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=1) + "\n")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
