"""The gaze link: pedestrians entering a side window, the pans that follow, and chance, checked on
hand-made tracks whose answers are counted by hand."""

import math

import numpy as np
import pytest

from avsn.evaluation.gaze import gaze_link, in_window

T = 40


def track(bearing_deg: float, dist_m: float = 5.0, appear_at: int = 10) -> np.ndarray:
    """One pedestrian, absent (NaN) until ``appear_at``, then standing at the bearing from the origin."""
    xy = np.full((T, 1, 2), np.nan)
    b = math.radians(bearing_deg)
    xy[appear_at:, 0] = (dist_m * math.cos(b), dist_m * math.sin(b))
    return xy


def still(yaw_deg: float = 0.0):
    return np.full(T, math.radians(yaw_deg)), np.zeros(T), np.zeros(T)


def test_windows_hold_the_bearings_of_the_camera_model():
    hits = in_window(np.radians([0.0, 30.0, -60.0, 45.0, 90.0]))
    assert hits[0].tolist() == [False, False, True, False, False]  # center
    assert hits[1].tolist() == [False, False, False, True, False]  # +30 deg: window 3
    assert hits[2].tolist() == [True, False, False, False, False]
    assert hits[3].tolist() == [False, False, False, True, True]  # between 3 and 4: both, 20 deg fields
    assert not hits[4].any()


def test_a_pan_toward_the_pedestrian_within_a_second_is_a_response_against_chance():
    w = np.where(np.arange(T) < 12, 2, 3)  # center, then one pan right-to-left (+1) at step 12
    link = gaze_link(*still(), track(30.0), w)
    assert (link.events, link.responses) == (1, 1)
    # chance: of the 30 steps with a full horizon, the +1 pan lies within 10 steps after t = 2..11
    assert link.chance_rate == pytest.approx(10 / 30)
    assert link.response_rate == 1.0


def test_a_fixed_gaze_never_responds():
    link = gaze_link(*still(), track(30.0), np.full(T, 2))
    assert (link.events, link.responses, link.chance_rate) == (1, 0, 0.0)


def test_no_event_when_the_pedestrian_is_far_in_the_selected_window_or_across_a_respawn():
    w = np.full(T, 2)
    assert gaze_link(*still(), track(30.0, dist_m=9.0), w).events == 0  # beyond max_dist_m
    assert gaze_link(*still(yaw_deg=30.0), track(30.0), w).events == 0  # dead ahead: the center window
    episode = np.where(np.arange(T) < 10, 0, 1)  # respawned as the pedestrian appears
    assert gaze_link(*still(), track(30.0), w, episode=episode).events == 0


def test_side_by_side_reads_the_common_arguments_and_names_a_missing_policy(monkeypatch):
    import argparse
    import dataclasses

    from avsn.evaluation import side_by_side as sbs
    from avsn.evaluation.conditions import CONDITIONS

    p = argparse.ArgumentParser()
    sbs.add_arguments(p, default_minutes=7.0)
    args = p.parse_args(["--world", "island"])
    assert (args.world, args.minutes, args.seed, args.checkpoint) == ("island", 7.0, 0, None)
    missing = dataclasses.replace(CONDITIONS["Active Vision"], needs="no policy file here")
    monkeypatch.setattr(sbs, "get_condition", lambda name, checkpoint=None: missing)
    with pytest.raises(SystemExit, match=r"check\.py: no policy to check: no policy file here"):
        sbs.side_by_side(print, args, "check.py")
