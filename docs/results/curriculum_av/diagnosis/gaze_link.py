"""Is active vision used? Window usage and the link between pans and pedestrians (issue 11's
target), for the learned policy and for ``goal_seek_scan`` (which pans on a schedule, blind to
people: the control any gap is read against).

    python docs/results/curriculum_av/diagnosis/gaze_link.py --minutes 10
    python docs/results/curriculum_av/diagnosis/gaze_link.py --checkpoint POLICY.pt --world island

Both run side by side (a process each, one torch thread) in the ``Active Vision`` condition's
environment from the same episode seed (``avsn.evaluation.side_by_side``). Prints one JSON line
per policy: the share of steps in each window, the pans, and
:func:`avsn.evaluation.gaze.gaze_link` (pedestrians within 8 m entering a window other than the
selected one; how often the gaze moved toward it within 1 s, against how often it moved that way
from any step).
"""

import argparse
import json
import logging

import numpy as np

from avsn.evaluation.gaze import gaze_link
from avsn.evaluation.metrics import histograms
from avsn.evaluation.side_by_side import add_arguments, drive_one, side_by_side
from avsn.limits import MAX_PEDESTRIANS


def run(name: str, policy_kwargs: dict, args, env_kwargs: dict) -> dict:
    peds = []

    def keep_pedestrians(info):  # [P,2], padded with NaN to the records' pedestrian count
        xy = np.full((MAX_PEDESTRIANS, 2), np.nan)
        p = np.asarray(info["truth"]["ped_xy"], np.float64)[:MAX_PEDESTRIANS]
        xy[: len(p)] = p
        peds.append(xy)

    rec, _, _ = drive_one(name, policy_kwargs, args, env_kwargs, on_step=keep_pedestrians)
    window = rec["vis_window"].astype(np.int64)
    link = gaze_link(rec["yaw"], rec["x"], rec["y"], np.stack(peds), window, rec["episode"])
    usage = histograms(rec)["window_usage"] / len(window)
    row = {"policy": name, **policy_kwargs, "world": args.world, "sim_min": args.minutes, "seed": args.seed}
    row.update(window_share=[round(float(u), 3) for u in usage], pans=int(np.count_nonzero(np.diff(window))))
    row.update(link.as_dict())
    return row


def main() -> None:
    logging.basicConfig(level=logging.WARNING)
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_arguments(p, default_minutes=10.0)
    for row in side_by_side(run, p.parse_args(), "gaze_link.py"):
        print(json.dumps(row))


if __name__ == "__main__":
    main()
