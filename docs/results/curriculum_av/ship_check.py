"""Does a trained policy earn the supervisor's default? Issue 11's gate: more goals per < 0.5 m
pedestrian encounter than ``goal_seek_scan``, both driving the same world for the same sim minutes.

    python docs/results/curriculum_av/ship_check.py --checkpoint ../data/runs/av6/policy.pt
    python docs/results/curriculum_av/ship_check.py --minutes 20 --world island --seed 7

Both run side by side (a process each, one torch thread) in the environment of the ``Active
Vision`` condition of ``avsn-eval`` from the same episode seed, through the evaluation's own loop
and metrics (``avsn.evaluation.side_by_side``). Prints one JSON line per policy (goals, timeouts,
< 0.5 m encounters as 1 Hz samples, goals per encounter) and a last line with the verdict. A
gate, not the evaluation: the paper's numbers come from ``avsn-eval run`` (90 sim minutes a world).
"""

import argparse
import json
import logging

from avsn.evaluation.metrics import run_metrics
from avsn.evaluation.side_by_side import add_arguments, drive_one, side_by_side

KEYS = ("goals", "timeouts", "lt_0.5", "goals_per_lt_0.5", "success_rate", "pedestrian_collisions")


def check(name: str, policy_kwargs: dict, args, env_kwargs: dict) -> dict:
    arrays, policy_s, steps = drive_one(name, policy_kwargs, args, env_kwargs)
    m = run_metrics(arrays)
    row = {"policy": name, **policy_kwargs, "world": args.world, "sim_min": args.minutes, "seed": args.seed}
    row.update({k: m[k] for k in KEYS}, policy_ms_per_step=round(1e3 * policy_s / steps, 2))
    return row


def main() -> None:
    logging.basicConfig(level=logging.WARNING)
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_arguments(p, default_minutes=20.0)
    rows = side_by_side(check, p.parse_args(), "ship_check.py")
    for row in rows:
        print(json.dumps(row))
    mine, scripted = (r["goals_per_lt_0.5"] for r in rows)
    verdict = {"learned_goals_per_lt_0.5": mine, "goal_seek_scan": scripted, "earns_default": mine > scripted}
    print(json.dumps(verdict))


if __name__ == "__main__":
    main()
