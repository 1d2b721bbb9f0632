"""``avsn-sweep``: training runs, one per (condition, seed), as Ray jobs; their progress as a table.

    avsn-sweep run configs/sweeps/example.yaml --root runs/sweep            # local Ray, all CPUs
    avsn-sweep run SWEEP.yaml --root runs/sweep --ray-address auto          # an existing cluster
    avsn-sweep status runs/sweep                                            # the table, once

Each job runs the sweep file's command (default ``avsn.train_cli curriculum``) in its own log
folder ROOT/<condition>/seed<k>, from which it resumes: rerunning ``run`` continues unfinished
jobs and skips those whose progress.json says done. Needs the ``ray`` extra.
"""

from __future__ import annotations

import argparse
import logging
import sys

from avsn.config import ConfigError

from .session import RayMissing
from .sweep_config import load_sweep
from .sweep_jobs import plan_jobs, read_plan, write_plan
from .sweep_run import NoGpuInCluster, run_sweep
from .sweep_status import job_status, status_table

log = logging.getLogger("avsn.cluster")


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s [sweep] %(levelname)s %(message)s")
    ap = argparse.ArgumentParser(
        prog="avsn-sweep", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = ap.add_subparsers(dest="cmd", required=True)
    fmt = argparse.ArgumentDefaultsHelpFormatter
    r = sub.add_parser("run", help="run (or resume) every job of a sweep file on Ray", formatter_class=fmt)
    r.add_argument("sweep", help="the sweep YAML (conditions x seeds, the command)")
    r.add_argument("--root", required=True, help="the sweep's folder: ROOT/<condition>/seed<k> per job")
    r.add_argument(
        "--ray-address", default=None, help="an existing Ray cluster (auto, HOST:6379, ray://HOST:10001)"
    )
    r.add_argument("--num-cpus", type=int, default=None, help="a local Ray's CPUs (default: all)")
    r.add_argument("--refresh-s", type=float, default=30.0, help="seconds between progress tables")
    s = sub.add_parser("status", help="print the progress table of a sweep folder", formatter_class=fmt)
    s.add_argument("root")
    args = ap.parse_args(argv)
    if args.cmd == "status":
        try:
            jobs = read_plan(args.root)
        except FileNotFoundError as err:
            ap.error(str(err))
        print(status_table([job_status(j) for j in jobs]))
        return 0
    try:
        cfg = load_sweep(args.sweep)
    except ConfigError as err:
        ap.error(str(err))
    jobs = plan_jobs(cfg, args.root)
    write_plan(args.root, args.sweep, jobs)
    try:
        outcome = run_sweep(
            jobs, address=args.ray_address, num_cpus=args.num_cpus, max_retries=cfg.max_retries,
            refresh_s=args.refresh_s,
        )  # fmt: skip
    except (RayMissing, NoGpuInCluster) as err:
        ap.error(str(err))
    log.info(
        "%d jobs finished now, %d were done before, %d failed",
        len(outcome.finished), len(outcome.skipped), len(outcome.failed),
    )  # fmt: skip
    for name, why in outcome.failed.items():
        log.error("%s: %s", name, why)
    return 0 if outcome.ok else 1


if __name__ == "__main__":
    sys.exit(main())
