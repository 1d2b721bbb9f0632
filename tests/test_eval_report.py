"""avsn-eval report on constructed units: negative distances are reported as collisions, and a run
with fewer than G goals says so instead of drawing empty axes."""

from __future__ import annotations

import json

import numpy as np

from avsn.evaluation.cli import write_report
from avsn.evaluation.plots import risk_windows_figure
from avsn.evaluation.records import FIELDS, save_records
from avsn.evaluation.report import collect

CONDITION, SLUG, WORLD = "Nav2 (forward)", "nav2_forward", "island"


def _unit(out, n=600, goals=(100, 300, 500)):
    """One 60 s unit: the closest pedestrian walks from 2 m into the rover (to -0.2 m) and away."""
    rec = {k: np.zeros(n, dtype=t) for k, t in FIELDS.items()}
    rec["time_s"] = (np.arange(n) + 1) / 10.0
    d = np.full((n, 3), np.inf)
    d[:, 0] = np.abs(np.linspace(-2.2, 2.2, n)) - 0.2  # below 0 around the middle: bodies overlap
    rec["ped_dist_m"] = d
    rec["ped_contact"] = d[:, 0] <= 0.0
    rec["goal_reached"][list(goals)] = True
    rec["goal_x"][:] = 5.0
    uid = f"{SLUG}__{WORLD}__s0__k000"
    save_records(out / "units" / f"{uid}.npz", rec)
    meta = {"unit": uid, "condition": CONDITION, "world": WORLD, "seed": 0, "segment": 0,
            "sim_min_per_wall_min": 3.0, "policy_ms_per_step": 1.0}  # fmt: skip
    (out / "units" / f"{uid}.json").write_text(json.dumps(meta))
    settings = {"conditions": [CONDITION], "worlds": [WORLD], "minutes": 1.0, "seeds": [0],
                "segment_minutes": 1.0, "source": "sim", "world_seed": 0,
                "num_pedestrians": None}  # fmt: skip
    manifest = {"settings": settings, "units": [uid], "missing_conditions": {}, "git_commit": ""}
    (out / "manifest.json").write_text(json.dumps(manifest))
    return rec


def test_negative_distances_are_reported_and_counted_as_collisions(tmp_path):
    rec = _unit(tmp_path)
    expected = int(np.sum(rec["ped_contact"][1:] & ~rec["ped_contact"][:-1]))  # one walk-through
    assert expected == 1
    report = (write_report(tmp_path)).read_text()
    assert "## Collisions" in report and "bodies overlap" in report
    assert "1 pedestrian collision in all" in report
    assert f"{WORLD}, {CONDITION} (-0.20 m)" in report  # the negative min_ped_dist_m, named
    table1 = (tmp_path / "table1.md").read_text()
    assert "Notes." in table1 and f"- {WORLD}, {CONDITION}: 1 pedestrian collision (" in table1
    assert "deepest overlap 0.20 m" in table1
    csv = (tmp_path / "table1.csv").read_text().splitlines()
    assert "pedestrian_collisions" in csv[0]


def test_fewer_than_g_goals_is_said_on_the_figure_and_in_the_report(tmp_path):
    _unit(tmp_path)  # 3 goals, G = 10: no risk window
    _, cells = collect(tmp_path, goals_per_window=10)
    assert len(cells[(CONDITION, WORLD)].windows) == 0
    fig = risk_windows_figure(cells, goals_per_window=10)
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert any("fewer than G = 10 goals" in t and f"{CONDITION}: 3 goals" in t for t in texts)
    report = write_report(tmp_path).read_text()
    assert (
        f"Fewer than G = 10 goals reached, so no risk window and no test: {WORLD}, {CONDITION} (3 goals)"
        in report
    )
    assert (tmp_path / "risk_windows.png").stat().st_size > 1000
    # with G = 3 there is one window and no note
    _, cells = collect(tmp_path, goals_per_window=3)
    fig = risk_windows_figure(cells, goals_per_window=3)
    assert not [t for ax in fig.axes for t in ax.texts]
