"""Metrics on constructed traces: 1 Hz sampling, Table 1 bands, goals, collisions, windows."""

from __future__ import annotations

import math

import numpy as np
import pytest

from avsn.evaluation import metrics as M
from avsn.evaluation.records import FIELDS, concatenate


def _records(n: int, **over) -> dict:
    rec = {k: np.zeros(n, dtype=t) for k, t in FIELDS.items()}
    rec["time_s"] = (np.arange(n) + 1) / 10.0
    rec["ped_dist_m"] = np.full((n, 3), np.inf, np.float64)
    rec["goal_x"][:] = 10.0
    for k, v in over.items():
        rec[k] = v
    return rec


def test_1hz_sampling_and_exclusive_bands():
    # 20 s at 10 Hz; the closest of three pedestrians follows a constructed trace
    n = 200
    trace = np.full(n, 5.0)
    per_second = [0.1, 0.49, 0.5, 0.79, 0.8, 1.19, 1.2, 3.0, 0.3, 0.7] + [5.0] * 10
    for s, d in enumerate(per_second):
        trace[s * 10 + 9] = d  # the row at t = s + 1 seconds
        trace[s * 10 + 4] = 0.0  # a 10 Hz row between samples must not count
    ped = np.full((n, 3), np.inf, np.float64)
    ped[:, 1] = trace
    ped[:, 0] = trace + 0.5  # another pedestrian, farther
    rec = _records(n, ped_dist_m=ped)
    s = M.sample_1hz(rec)
    assert len(s) == 20 and np.allclose(rec["time_s"][s], np.arange(1, 21))
    d1 = M.d_min(rec)[s]
    assert M.encounter_counts(d1) == (3, 3, 2)  # [0.1, 0.49, 0.3], [0.5, 0.79, 0.7], [0.8, 1.19]
    rec["goal_reached"][[50, 120, 180]] = True
    m = M.run_metrics(rec)
    assert (m["lt_0.5"], m["0.5_0.8"], m["0.8_1.2"], m["goals"]) == (3, 3, 2, 3)
    assert m["goals_per_lt_0.5"] == pytest.approx(1.0)
    assert m["goals_per_all_lt_0.8"] == pytest.approx(3 / 6)
    assert m["min_ped_dist_m"] == pytest.approx(0.1, abs=1e-6)
    assert m["share_intimate"] == pytest.approx(2 / 20)  # 0.1 and 0.3 m are below 0.45 m


def test_intimate_share_recount():
    d = np.array([0.1, 0.44, 0.45, 1.0, 1.2, 3.0, 4.0])
    ped = np.full((70, 3), np.inf, np.float64)
    ped[9::10, 0] = d
    m = M.run_metrics(_records(70, ped_dist_m=ped))
    assert m["share_intimate"] == pytest.approx(2 / 7)
    assert m["share_personal"] == pytest.approx(2 / 7)
    assert m["share_social"] == pytest.approx(2 / 7)


def test_paper_table1_row_reading():
    # Construction, Nav2 (forward): 92, 65, 124, 278 goals -> 3.02 and 1.77 as printed
    assert M.ratio(278, 92) == pytest.approx(3.02, abs=0.005)
    assert M.ratio(278, 92 + 65) == pytest.approx(1.77, abs=0.005)
    assert M.ratio(5, 0) == math.inf and math.isnan(M.ratio(0, 0))


def test_collisions_are_counted_as_contact_events():
    blocked = np.zeros(50, bool)
    blocked[[3, 4, 5, 20, 30, 31]] = True
    contact = np.zeros(50, bool)
    contact[0:2] = True
    m = M.run_metrics(_records(50, blocked=blocked, ped_contact=contact))
    assert m["obstacle_collisions"] == 3 and m["obstacle_contact_s"] == pytest.approx(0.6)
    assert m["pedestrian_collisions"] == 1 and m["pedestrian_contact_s"] == pytest.approx(0.2)


def test_goal_episodes_path_efficiency_and_time_per_goal():
    n = 60
    x = np.r_[np.linspace(0.1, 3.0, 30), np.full(30, 3.0)]
    rec = _records(n, x=x)
    rec["goal_x"][:] = 3.3  # first goal 3.3 m ahead of the start (reached at 0.3 m)
    rec["goal_reached"][29] = True
    rec["goal_x"][29:] = 0.0  # the next goal, then a timeout respawn
    rec["timed_out"][59] = True
    rec["x"][59] = -5.0  # the respawn jump is not travel
    eps = M.goal_episodes(rec)
    assert [e.outcome for e in eps] == ["reached", "timeout"]
    assert eps[0].duration_s == pytest.approx(3.0)
    m = M.run_metrics(rec)
    assert m["success_rate"] == pytest.approx(0.5) and m["timeouts"] == 1
    # start at x = 0.1 (first row), travelled 2.9 m, straight line to the 0.3 m circle 2.9 m
    assert m["path_efficiency"] == pytest.approx(1.0, abs=1e-6)
    assert m["time_per_goal_s"] == pytest.approx(3.0)
    assert m["path_length_m"] == pytest.approx(2.9)


def test_alignment_error_uses_robot_yaw_plus_window_yaw():
    rec = _records(4)
    rec["goal_x"][:] = 0.0
    rec["goal_y"][:] = 1.0  # goal straight left (+90 deg)
    rec["yaw"][:] = [0.0, 0.0, np.pi / 2, np.pi]
    rec["vis_window"][:] = [2, 4, 2, 4]  # centre, +60 (left), centre, +60
    err = M.alignment_errors_deg(rec)
    assert np.allclose(err, [90.0, 30.0, 0.0, 150.0])  # last: view at 180 + 60 = -120 deg
    h = M.histograms(rec)
    assert h["alignment"].sum() == 4 and len(h["alignment"]) == 36
    assert h["alignment"][6] == 1 and h["alignment"][18] == 1  # 30 deg -> bin [30, 35), 90 -> [90, 95)
    assert h["window_usage"].tolist() == [0, 0, 2, 0, 2]


def test_risk_windows_of_ten_goals():
    n = 1000  # 100 s
    ped = np.full((n, 3), np.inf, np.float64)
    risky_seconds = [3, 7, 12, 55, 56, 57, 90]
    for s in risky_seconds:
        ped[s * 10 - 1, 0] = 0.2  # the 1 Hz row at t = s
    rec = _records(n, ped_dist_m=ped)
    ends = [k * 40 + 39 for k in range(25)]  # a goal every 4 s: 25 goals, rows 39, 79, ...
    rec["goal_reached"][ends] = True
    w = M.risk_windows(rec, 10)
    # window 1: rows 0..399 (t <= 40 s): seconds 3, 7, 12; window 2: rows 400..799: 55, 56, 57
    # (second 90 lies in the unfinished third window, dropped)
    assert w.tolist() == [0.3, 0.3]


def test_concatenated_units_censor_goals_at_the_boundary():
    a = _records(30)
    a["goal_reached"][9] = True
    b = _records(30)
    b["goal_reached"][19] = True
    rec = concatenate([a, b])
    assert np.allclose(np.diff(rec["time_s"]), 0.1)
    assert rec["unit_start"].tolist().count(True) == 2
    eps = M.goal_episodes(rec)
    assert len(eps) == 2 and eps[1].start_row == 30
    assert eps[1].duration_s == pytest.approx(2.0)
