"""Does a trained policy earn the supervisor's default? Issue 11's gate: more goals per < 0.5 m
pedestrian encounter than ``goal_seek_scan``, both driving the same world for the same sim minutes.

    python docs/results/curriculum_av/ship_check.py --checkpoint ../data/runs/av6/policy.pt
    python docs/results/curriculum_av/ship_check.py --minutes 20 --world island --seed 7

Both run side by side (a process each) in the environment of the ``Active Vision`` condition of
``avsn-eval`` (its shipped attention model as heat source, the world's own pedestrians, 207 s goal
timeouts with respawn) from the same episode seed, through the evaluation's own loop
(``avsn.evaluation.units.drive``) and metrics. Prints one JSON line per policy (goals, timeouts,
< 0.5 m encounters as 1 Hz samples, goals per encounter) and a last line with the verdict. A
gate, not the evaluation: the paper's numbers come from ``avsn-eval run`` (90 sim minutes a world).
"""

import argparse
import json
import logging
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import torch
from tqdm import tqdm

from avsn.agent.policy import load_policy
from avsn.envs.sources import EnvSource
from avsn.evaluation.conditions import WORLDS, get_condition
from avsn.evaluation.metrics import run_metrics
from avsn.evaluation.units import CONTROL_HZ, drive

KEYS = ("goals", "timeouts", "lt_0.5", "goals_per_lt_0.5", "success_rate", "pedestrian_collisions")


def check(name: str, policy_kwargs: dict, args, env_kwargs: dict) -> dict:
    """One policy's run, in its own process: one torch thread (two processes on two cores; torch's
    default of two threads each makes an attention-heat step about 10x slower)."""
    torch.set_num_threads(1)
    steps = round(args.minutes * 60 * CONTROL_HZ)
    source = EnvSource(args.world, world_seed=args.world_seed, env_kwargs=env_kwargs)
    try:
        with tqdm(total=steps, desc=name, unit="step", leave=False) as bar:
            arrays, policy_s = drive(load_policy(name, **policy_kwargs), source, steps, args.seed, bar.update)
    finally:
        source.close()
    m = run_metrics(arrays)
    row = {"policy": name, **policy_kwargs, "world": args.world, "sim_min": args.minutes, "seed": args.seed}
    row.update({k: m[k] for k in KEYS}, policy_ms_per_step=round(1e3 * policy_s / steps, 2))
    return row


def main() -> None:
    logging.basicConfig(level=logging.WARNING)
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", help="the dreamer policy's weights (default: the shipped one)")
    p.add_argument("--world", default="inspection", choices=WORLDS)
    p.add_argument("--minutes", type=float, default=20.0, help="sim minutes per policy")
    p.add_argument("--seed", type=int, default=0, help="the episode seed both policies start from")
    p.add_argument("--world-seed", type=int, default=0)
    args = p.parse_args()
    cond = get_condition("Active Vision", args.checkpoint)
    if cond.policy is None:
        raise SystemExit(f"ship_check.py: no policy to check: {cond.needs}")
    runs = [(cond.policy, cond.policy_kwargs), ("goal_seek_scan", {})]
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:  # a core each
        rows = list(pool.map(check, *zip(*runs, strict=True), [args] * 2, [cond.env_kwargs] * 2))
    for row in rows:
        print(json.dumps(row))
    mine, scripted = (r["goals_per_lt_0.5"] for r in rows)
    verdict = {"learned_goals_per_lt_0.5": mine, "goal_seek_scan": scripted, "earns_default": mine > scripted}
    print(json.dumps(verdict))


if __name__ == "__main__":
    main()
