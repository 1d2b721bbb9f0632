"""Metrics of one run from its ground-truth records (paper section 4, Table 1, plus the literature's).

Sampling: the paper counts "time steps" of the minimum robot-pedestrian distance at 1 Hz of sim
time; :func:`sample_1hz` keeps the 10 Hz rows that fall on whole sim seconds. ``d_min`` is the
smallest rover-to-pedestrian distance of a row (surface to surface, the simulator's ground truth;
inf when no pedestrian is active).

Table 1 bands (:func:`encounter_counts`): we read the columns as exclusive bands,
``<0.5`` = d < 0.5, ``<0.8`` = 0.5 <= d < 0.8, ``<1.2`` = 0.8 <= d < 1.2 m. The paper's own numbers
require it: Goals per all <0.8m = Goals / (<0.5 + <0.8) (e.g. Construction, Nav2 (forward):
278 / (92 + 65) = 1.77 as printed, whereas 278 / 65 = 4.28), and in several rows the <1.2 count is
smaller than the <0.8 count (Inspection, Nav2 (forward): 250 then 239), impossible for cumulative
thresholds. "all <0.8m includes encounters with d_min < 0.5 m" is then the sum of the first two.

Goals: a goal starts at a reset, after a reached goal, or after a timeout respawn, and ends reached
(success), timed out (failure) or cut off by the end of a unit (censored, not counted either way).
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np

from avsn.camera_model import WINDOW_YAWS_DEG

CONTROL_HZ = 10
BANDS_M = (0.5, 0.8, 1.2)
GOAL_RADIUS_M = 0.3
# Hall's proxemic zones (m), the ones the social-navigation literature reports against
INTIMATE_M, PERSONAL_M, SOCIAL_M = 0.45, 1.2, 3.6
ALIGN_BINS = 36  # over 0..180 deg, 5 deg each (paper section 4)


def d_min(records: dict) -> np.ndarray:
    """Closest pedestrian distance per row (inf where none)."""
    d = records["ped_dist_m"]
    return d.min(axis=1).astype(np.float64) if d.shape[1] else np.full(len(d), np.inf)


def sample_1hz(records: dict) -> np.ndarray:
    """Indices of the rows at whole sim seconds (1 Hz)."""
    ticks = np.round(records["time_s"] * CONTROL_HZ).astype(np.int64)
    return np.nonzero(ticks % CONTROL_HZ == 0)[0]


def encounter_counts(dmin_1hz: np.ndarray, bands=BANDS_M) -> tuple[int, ...]:
    """Counts of 1 Hz samples in the exclusive bands [0, b0), [b0, b1), [b1, b2)."""
    edges = (-np.inf, *bands)
    return tuple(int(np.sum((dmin_1hz >= lo) & (dmin_1hz < hi))) for lo, hi in itertools.pairwise(edges))


def ratio(num: float, den: float) -> float:
    """num / den; inf for a positive num over zero (no encounter at all), nan for 0 / 0."""
    if den == 0:
        return math.inf if num > 0 else math.nan
    return num / den


def rising_edges(flags: np.ndarray) -> int:
    f = np.asarray(flags, bool)
    return int(np.sum(f[1:] & ~f[:-1]) + (f[0] if len(f) else 0))


@dataclasses.dataclass
class GoalEpisode:
    start_row: int  # first row of the pursuit
    end_row: int  # the row of the event that ended it
    outcome: str  # "reached" | "timeout"
    start_xy: np.ndarray
    goal_xy: np.ndarray
    duration_s: float
    path_m: float


def travel_m(records: dict) -> np.ndarray:
    """Distance driven in each row's step (m); respawns and unit resets are not travel."""
    n = len(records["time_s"])
    xy = np.stack([records["x"], records["y"]], 1)
    step = np.r_[0.0, np.hypot(*np.diff(xy, axis=0).T)] if n else np.zeros(0)
    step[records["timed_out"] | records.get("unit_start", np.zeros(n, bool))] = 0.0
    return step


def goal_episodes(records: dict) -> list[GoalEpisode]:
    """Every finished goal of a run. The goal pursued in rows (s..e] is the row s-1's new goal."""
    n = len(records["time_s"])
    xy = np.stack([records["x"], records["y"]], 1)
    step = travel_m(records)
    starts_new = records.get("unit_start", np.zeros(n, bool))
    out = []
    start, t0, origin = 0, 0.0, xy[0] if n else None
    goal = np.array([records["goal_x"][0], records["goal_y"][0]]) if n else None
    for k in range(n):
        if starts_new[k] and k > 0:  # a unit boundary censors the goal in progress
            start, t0, origin = k, records["time_s"][k] - 0.1, xy[k]
            goal = np.array([records["goal_x"][k], records["goal_y"][k]])
            continue
        event = "reached" if records["goal_reached"][k] else "timeout" if records["timed_out"][k] else None
        if event is None:
            continue
        t1 = records["time_s"][k]
        out.append(
            GoalEpisode(start, k, event, origin, goal, float(t1 - t0), float(step[start : k + 1].sum()))
        )
        start, t0, origin = k + 1, t1, xy[k]
        goal = np.array([records["goal_x"][k], records["goal_y"][k]])
    return out


def alignment_errors_deg(records: dict) -> np.ndarray:
    """|bearing of the goal - (robot yaw + window yaw)| per row, degrees in [0, 180]."""
    bearing = np.arctan2(records["goal_y"] - records["y"], records["goal_x"] - records["x"])
    view = records["yaw"] + np.deg2rad(np.asarray(WINDOW_YAWS_DEG))[records["vis_window"].astype(int)]
    err = (bearing - view + np.pi) % (2 * np.pi) - np.pi
    return np.rad2deg(np.abs(err))


def histograms(records: dict) -> dict[str, np.ndarray]:
    events = records["goal_reached"] | records["timed_out"]
    valid = ~events  # at an event row the goal has just changed
    window = np.bincount(records["vis_window"].astype(int), minlength=len(WINDOW_YAWS_DEG))
    align, _ = np.histogram(alignment_errors_deg(records)[valid], bins=ALIGN_BINS, range=(0.0, 180.0))
    return {"window_usage": window, "alignment": align}


def run_metrics(records: dict) -> dict[str, float]:
    """Table 1 counts and the literature's superset for one run (or runs concatenated)."""
    dm = d_min(records)
    s = sample_1hz(records)
    d1 = dm[s]
    with_ped = np.isfinite(d1)
    n05, n08, n12 = encounter_counts(d1)
    goals = int(records["goal_reached"].sum())
    timeouts = int(records["timed_out"].sum())
    eps = goal_episodes(records)
    reached = [e for e in eps if e.outcome == "reached"]
    eff = [
        min(1.0, max(np.hypot(*(e.goal_xy - e.start_xy)) - GOAL_RADIUS_M, 0.0) / e.path_m)
        for e in reached
        if e.path_m > 1e-6
    ]
    n_rows = len(records["time_s"])

    def zone(lo: float, hi: float) -> float:
        if not with_ped.any():
            return math.nan
        return float(np.mean((d1[with_ped] >= lo) & (d1[with_ped] < hi)))

    return {
        "sim_s": n_rows / CONTROL_HZ,
        "samples_1hz": len(s),
        "lt_0.5": n05,
        "0.5_0.8": n08,
        "0.8_1.2": n12,
        "goals": goals,
        "goals_per_lt_0.5": ratio(goals, n05),
        "goals_per_all_lt_0.8": ratio(goals, n05 + n08),
        "timeouts": timeouts,
        "success_rate": ratio(goals, goals + timeouts),
        "timeout_rate": ratio(timeouts, goals + timeouts),
        "obstacle_collisions": rising_edges(records["blocked"]),
        "obstacle_contact_s": float(records["blocked"].sum()) / CONTROL_HZ,
        "pedestrian_collisions": rising_edges(records["ped_contact"]),
        "pedestrian_contact_s": float(records["ped_contact"].sum()) / CONTROL_HZ,
        "min_ped_dist_m": float(d1[with_ped].min()) if with_ped.any() else math.nan,
        "mean_ped_dist_m": float(d1[with_ped].mean()) if with_ped.any() else math.nan,
        "share_intimate": zone(-np.inf, INTIMATE_M),
        "share_personal": zone(INTIMATE_M, PERSONAL_M),
        "share_social": zone(PERSONAL_M, SOCIAL_M),
        "path_length_m": float(travel_m(records).sum()),
        "path_efficiency": float(np.mean(eff)) if eff else math.nan,
        "time_per_goal_s": float(np.mean([e.duration_s for e in reached])) if reached else math.nan,
        "risk_s_per_goal": ratio(n05, goals),
    }


def risk_windows(records: dict, goals_per_window: int = 10, threshold_m: float = BANDS_M[0]) -> np.ndarray:
    """Risk seconds per goal of each window of G consecutive reached goals (paper section 4).

    Window j runs from just after the (jG)-th reached goal (the run's start for j = 0) up to and
    including the ((j+1)G)-th; its value is the number of 1 Hz samples with d_min < threshold in it,
    divided by G. A trailing window with fewer than G goals is dropped.
    """
    g = goals_per_window
    s = sample_1hz(records)
    risky = np.zeros(len(records["time_s"]), bool)
    risky[s] = d_min(records)[s] < threshold_m
    ends = np.nonzero(records["goal_reached"])[0]
    out, lo = [], 0
    for j in range(len(ends) // g):
        hi = ends[(j + 1) * g - 1]
        out.append(risky[lo : hi + 1].sum() / g)
        lo = hi + 1
    return np.asarray(out, np.float64)
