"""The ``avsn-bench-latency`` command."""

from __future__ import annotations

import json
import os
import platform
import sys
from pathlib import Path

import numpy as np

from avsn.cli_help import HelpParser
from avsn.runtime import sched, semaphores
from avsn.runtime.shm import list_segments, unlink_segment

from . import __doc__ as latency_doc
from .load import BusyLoad, load_average
from .pairs import ENDS, available, merge, parse_scheduling, run_pair
from .payloads import MiB, payload_specs
from .report import markdown, render, targets
from .stages import copy_cost, detection, idle_cpu, pipeline


def main(argv: list[str] | None = None) -> int:
    p = HelpParser(
        prog="avsn-bench-latency",
        description=latency_doc.split("\n\n")[0],
    )
    p.add_argument("--transports", default="blocks,queue,pipe,iceoryx2,zmq")
    p.add_argument("--payloads", default="64B,r1_observation,fisheye_frame,8MiB")
    p.add_argument("--schedules", default="paced,back-to-back")
    p.add_argument(
        "--waits",
        default="futex",
        help="comma list of how blocks wait (futex,spin,yield,sleep; iceoryx2: spin,yield,sleep)",
    )
    p.add_argument(
        "--scheds",
        default="fair",
        help="comma list of how the receiver is scheduled: fair, nice[:NICE] (-5), fifo[:PRIO] (10); the "
        "sender and the --load processes stay fair (runtime/sched.py; nice and fifo need CAP_SYS_NICE "
        "or raised RLIMIT_NICE / RLIMIT_RTPRIO)",
    )
    p.add_argument("--rate", type=float, default=500.0, help="paced rate for payloads < 1 MiB (Hz)")
    p.add_argument("--rate-large", type=float, default=50.0, help="paced rate for payloads >= 1 MiB (Hz)")
    p.add_argument("-n", type=int, default=2000, help="pings per run for payloads < 1 MiB")
    p.add_argument("--n-large", type=int, default=200, help="pings per run for payloads >= 1 MiB")
    p.add_argument("--sections", default="pairs,copy,detect,idle", help="pairs,copy,detect,pipeline,idle")
    p.add_argument("--pipeline-config", help="run config for the pipeline section (default graph)")
    p.add_argument("--pipeline-seconds", type=float, default=5.0)
    p.add_argument("--rounds", type=int, default=1, help="repeat every run this often, interleaved")
    p.add_argument("--quick", action="store_true", help="a tenth of the pings (a smoke run)")
    p.add_argument("--load", type=int, default=0, help="busy processes to run meanwhile (a loaded machine)")
    p.add_argument("--json", help="also write the results as JSON to this file ('-' for stdout)")
    p.add_argument("--markdown", help="also write the results as markdown tables to this file")
    p.add_argument("--from-json", help="do not measure: render the results of an earlier --json run")
    args = p.parse_args(argv)
    if args.from_json:
        results = json.loads(Path(args.from_json).read_text())
        print(render(results))
        if args.markdown:
            Path(args.markdown).write_text(markdown(results) + "\n")
        return 0

    specs = payload_specs()
    transports = [t for t in args.transports.split(",") if t]
    payloads = [s for s in args.payloads.split(",") if s]
    sections = set(args.sections.split(","))
    bad = [t for t in transports if t not in ENDS] + [s for s in payloads if s not in specs]
    if bad:
        print(f"avsn-bench-latency: error: unknown transport or payload '{bad[0]}'", file=sys.stderr)
        return 2
    try:
        scheds = [parse_scheduling(x) for x in args.scheds.split(",") if x]
    except ValueError as e:
        print(f"avsn-bench-latency: error: --scheds: {e}", file=sys.stderr)
        return 2
    for s in scheds:
        problem = sched.permission_problem(s)
        if problem:
            print(f"avsn-bench-latency: error: --scheds {s.describe()}: {problem}", file=sys.stderr)
            return 2
    args.scheds = scheds
    scale = 10 if args.quick else 1
    run_id = f"bench{os.getpid()}"
    results = {
        "machine": f"{platform.machine()} {os.cpu_count()} cpus, Python {platform.python_version()}, "
        f"numpy {np.__version__}, load average {os.getloadavg()[0]:.1f} at start",
        "command": " ".join(["avsn-bench-latency", *(argv if argv is not None else sys.argv[1:])]),
        "pairs": [],
        "skipped": {},
    }
    results["load"] = {"cpus": os.cpu_count(), "before": load_average(), "busy_processes": args.load}
    with BusyLoad(args.load):
        _measure(args, results, specs, transports, payloads, sections, scale, run_id)
    results["load"]["after"] = load_average()
    semaphores.forget()
    results["targets"] = targets(results)
    print(render(results))
    if args.markdown:
        Path(args.markdown).write_text(markdown(results) + "\n")
    if args.json:
        text = json.dumps(results, indent=1)
        if args.json == "-":
            print(text)
        else:
            Path(args.json).write_text(text)
    return 0


def _measure(args, results, specs, transports, payloads, sections, scale, run_id) -> None:
    try:
        if "pairs" in sections:
            todo = []
            for t in transports:
                why = available(t)
                if why:
                    results["skipped"][t] = why
                    continue
                waits = args.waits.split(",") if t in ("blocks", "iceoryx2") else ["blocking"]
                if t == "iceoryx2":  # its binding has no futex wait: poll as the fastest asked-for mode
                    waits = [w for w in waits if w != "futex"] or ["yield"]
                for size in payloads:
                    for schedule in args.schedules.split(","):
                        for wait in waits:
                            todo.extend((t, size, schedule, wait, policy) for policy in args.scheds)
            try:
                from tqdm import tqdm

                todo_iter = tqdm(todo * args.rounds, desc="transport runs", file=sys.stderr)
            except ImportError:
                todo_iter = todo * args.rounds
            # rounds interleave the transports, so that every one of them sees the same mix of
            # machine conditions (this box is shared); samples of all rounds are pooled
            done: dict[tuple, list[dict]] = {key: [] for key in todo}
            for key in todo_iter:
                t, size, schedule, wait, policy = key
                spec = specs[size]
                large = spec.payload_bytes >= MiB
                n = max(20, (args.n_large if large else args.n) // scale)
                rate = args.rate_large if large else args.rate
                done[key].append(run_pair(t, size, spec, n, schedule, rate, wait, run_id, policy))
            results["pairs"] = [merge(v) for v in done.values()]
        if "copy" in sections:
            results["copy"] = copy_cost(max(20, 300 // scale), run_id)
        if "detect" in sections:
            results["detect"] = detection(max(2, 10 // scale), heartbeat_s=0.1)
        if "pipeline" in sections:
            results["pipeline"] = pipeline(args.pipeline_config, args.pipeline_seconds)
        if "idle" in sections:
            results["idle_cpu"] = idle_cpu(args.waits.split(","), 5.0 / scale, run_id)
    finally:
        for name in list_segments(run_id):
            unlink_segment(name)


if __name__ == "__main__":
    sys.exit(main())
