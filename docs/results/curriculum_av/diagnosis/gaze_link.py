"""Is active vision used? Window usage and the link between pans and pedestrians (issue 11's
target), for the learned policy and for ``goal_seek_scan`` (which pans on a schedule, blind to
people: its responses should sit at chance).

    python docs/results/curriculum_av/diagnosis/gaze_link.py --minutes 10
    python docs/results/curriculum_av/diagnosis/gaze_link.py --checkpoint POLICY.pt --world island

Both run side by side (a process each, one torch thread) in the ``Active Vision`` condition's
environment through the evaluation's own loop, from the same episode seed. Prints one JSON line
per policy: the share of steps in each window and :func:`avsn.evaluation.gaze.gaze_link`
(pedestrians within 8 m entering a window other than the selected one; how often the gaze
moved toward it within 1 s, against how often it moved that way from any step).
"""

import argparse
import json
import logging
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import torch
from tqdm import tqdm

from avsn.agent.policy import load_policy
from avsn.envs.sources import EnvSource
from avsn.evaluation.conditions import WORLDS, get_condition
from avsn.evaluation.gaze import gaze_link
from avsn.evaluation.units import CONTROL_HZ, drive
from avsn.limits import MAX_PEDESTRIANS


def run(name: str, policy_kwargs: dict, args, env_kwargs: dict) -> dict:
    torch.set_num_threads(1)  # two processes on two cores
    steps = round(args.minutes * 60 * CONTROL_HZ)
    peds = []

    def keep_pedestrians(info):  # [P,2], padded with NaN to the records' pedestrian count
        xy = np.full((MAX_PEDESTRIANS, 2), np.nan)
        p = np.asarray(info["truth"]["ped_xy"], np.float64)[:MAX_PEDESTRIANS]
        xy[: len(p)] = p
        peds.append(xy)

    source = EnvSource(args.world, world_seed=args.world_seed, env_kwargs=env_kwargs)
    try:
        with tqdm(total=steps, desc=name, unit="step", leave=False) as bar:
            policy = load_policy(name, **policy_kwargs)
            rec, _ = drive(policy, source, steps, args.seed, bar.update, keep_pedestrians)
    finally:
        source.close()
    link = gaze_link(rec["yaw"], rec["x"], rec["y"], np.stack(peds), rec["vis_window"], rec["episode"])
    usage = np.bincount(rec["vis_window"].astype(np.int64), minlength=5) / len(rec["vis_window"])
    pans = int(np.count_nonzero(np.diff(rec["vis_window"].astype(np.int64))))
    row = {"policy": name, **policy_kwargs, "world": args.world, "sim_min": args.minutes, "seed": args.seed}
    row.update(window_share=[round(float(u), 3) for u in usage], pans=pans, **link.as_dict())
    return row


def main() -> None:
    logging.basicConfig(level=logging.WARNING)
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", help="the dreamer policy's weights (default: the shipped one)")
    p.add_argument("--world", default="inspection", choices=WORLDS)
    p.add_argument("--minutes", type=float, default=10.0, help="sim minutes per policy")
    p.add_argument("--seed", type=int, default=0, help="the episode seed both policies start from")
    p.add_argument("--world-seed", type=int, default=0)
    args = p.parse_args()
    cond = get_condition("Active Vision", args.checkpoint)
    if cond.policy is None:
        raise SystemExit(f"gaze_link.py: no policy to check: {cond.needs}")
    runs = [(cond.policy, cond.policy_kwargs), ("goal_seek_scan", {})]
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        rows = list(pool.map(run, *zip(*runs, strict=True), [args] * 2, [cond.env_kwargs] * 2))
    for row in rows:
        print(json.dumps(row))


if __name__ == "__main__":
    main()
