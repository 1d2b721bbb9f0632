"""A learned policy and ``goal_seek_scan`` side by side, a process and one torch thread each, in
the ``Active Vision`` condition's environment (its shipped attention model as heat source, the
world's own pedestrians, 207 s goal timeouts with respawn), from the same episode seed, through
the evaluation's own loop. The diagnosis scripts of docs/results/curriculum_av (the ship check,
the gaze link) are built on it:

    p = argparse.ArgumentParser(); add_arguments(p, default_minutes=10.0)
    # one_policy(name, policy_kwargs, args, env_kwargs) -> a row, run in its own process
    rows = side_by_side(one_policy, p.parse_args(), "my_check.py")
"""

from __future__ import annotations

import argparse
import multiprocessing
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from avsn.evaluation.conditions import WORLDS, get_condition
from avsn.evaluation.units import CONTROL_HZ, drive

SCRIPTED = "goal_seek_scan"


def add_arguments(p: argparse.ArgumentParser, default_minutes: float) -> None:
    p.add_argument("--checkpoint", help="the dreamer policy's weights (default: the shipped one)")
    p.add_argument("--world", default="inspection", choices=WORLDS)
    p.add_argument("--minutes", type=float, default=default_minutes, help="sim minutes per policy")
    p.add_argument("--seed", type=int, default=0, help="the episode seed both policies start from")
    p.add_argument("--world-seed", type=int, default=0)


def drive_one(
    name: str, policy_kwargs: dict, args, env_kwargs: dict, on_step=None
) -> tuple[dict[str, np.ndarray], float, int]:
    """One policy's run in this process: the records, the seconds in ``act`` and the steps. One
    torch thread: with torch's default of two in each of two processes, an attention-heat step
    is about 10x slower."""
    import torch
    from tqdm import tqdm

    from avsn.agent.policy import load_policy
    from avsn.envs.sources import EnvSource

    torch.set_num_threads(1)  # this worker process's entry point
    steps = round(args.minutes * 60 * CONTROL_HZ)
    source = EnvSource(args.world, world_seed=args.world_seed, env_kwargs=env_kwargs)
    try:
        policy = load_policy(name, **policy_kwargs)
        with tqdm(total=steps, desc=name, unit="step", leave=False) as bar:
            records, policy_s = drive(policy, source, steps, args.seed, bar.update, on_step)
    finally:
        source.close()
    return records, policy_s, steps


def side_by_side(one_policy: Callable[..., dict], args, script: str) -> list[dict]:
    """``one_policy(name, policy_kwargs, args, env_kwargs) -> row`` for the learned policy and for
    ``goal_seek_scan``, in two processes; their rows in that order. Exits naming what is missing
    when there is no learned policy to run."""
    cond = get_condition("Active Vision", args.checkpoint)
    if cond.policy is None:
        raise SystemExit(f"{script}: no policy to check: {cond.needs}")
    runs = [(cond.policy, cond.load_kwargs(args.seed)), (SCRIPTED, {})]
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:  # a core each
        return list(pool.map(one_policy, *zip(*runs, strict=True), [args] * 2, [cond.env_kwargs] * 2))
