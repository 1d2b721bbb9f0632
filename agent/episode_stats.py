"""Per-episode summaries of what the environments report, one running record per environment.

Always: ``return`` and ``length``. From the keys an environment's ``info`` carries (the AVSN
environments carry all of them; CartPole none), each only when present:

- ``reward/<term>``: every reward term summed over the episode (``info["reward_terms"]``);
- ``goals``, ``timeouts``, ``success`` = goals / (goals + timeouts) (``info["events"]``), and
  ``time_to_goal_s``: mean sim seconds from an episode start, goal or timeout to the next goal;
- ``near_<d>m_steps``: steps whose nearest pedestrian was closer than the band's upper edge, in the
  exclusive bands d < 0.5, [0.5, 0.8), [0.8, 1.2) m of Table 1 (``info["truth"]["ped_dist_m"]``);
- ``window_<k>``: the share of steps spent looking through view window k (observation
  ``vis_window``).
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np

NEAR_BANDS_M = (0.5, 0.8, 1.2)
NUM_WINDOWS = 5


class EpisodeStats:
    """Accumulates one episode; :meth:`summary` gives the flat record."""

    def __init__(self):
        self.sums: dict[str, float] = defaultdict(float)
        self.length = 0
        self.goal_times: list[float] = []
        self.since_s: float | None = None
        self.windows = np.zeros(NUM_WINDOWS, np.int64)
        self.has_events = self.has_truth = self.has_windows = False

    def add(self, reward: float, info: dict[str, Any], obs: dict[str, Any]) -> None:
        self.length += 1
        self.sums["return"] += float(reward)
        for k, v in info.get("reward_terms", {}).items():
            self.sums[f"reward/{k}"] += float(v)
        truth = info.get("truth", {})
        time_s = float(truth["time_s"]) if "time_s" in truth else None
        if self.since_s is None:
            self.since_s = time_s
        events = info.get("events")
        if events is not None:
            self.has_events = True
            if events.get("goal_reached"):
                self.sums["goals"] += 1
                if time_s is not None and self.since_s is not None:
                    self.goal_times.append(time_s - self.since_s)
                self.since_s = time_s
            if events.get("timed_out"):
                self.sums["timeouts"] += 1
                self.since_s = time_s
        dist = truth.get("ped_dist_m")
        if dist is not None:
            self.has_truth = True
            d = float(np.min(dist)) if np.size(dist) else np.inf
            for hi in NEAR_BANDS_M:  # the first band whose upper edge is above d: exclusive bands
                if d < hi:
                    self.sums[f"near_{hi}m_steps"] += 1
                    break
        if "vis_window" in obs:
            self.has_windows = True
            self.windows[int(obs["vis_window"])] += 1

    def summary(self) -> dict[str, float]:
        out = {"return": self.sums["return"], "length": float(self.length)}
        out.update({k: v for k, v in self.sums.items() if k.startswith("reward/")})
        if self.has_events:
            goals, timeouts = self.sums["goals"], self.sums["timeouts"]
            out.update(goals=goals, timeouts=timeouts)
            out["success"] = goals / (goals + timeouts) if goals + timeouts else 0.0
            out["time_to_goal_s"] = float(np.mean(self.goal_times)) if self.goal_times else float("nan")
        if self.has_truth:
            out.update({f"near_{hi}m_steps": self.sums[f"near_{hi}m_steps"] for hi in NEAR_BANDS_M})
        if self.has_windows:
            share = self.windows / max(1, self.windows.sum())
            out.update({f"window_{k}": float(share[k]) for k in range(NUM_WINDOWS)})
        return out
