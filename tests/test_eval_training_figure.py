"""Figures 5/6 at points of training: each point's histograms are its evaluation's counts, summed
over the worlds named; a point that is not there is refused by name before anything is written."""

from __future__ import annotations

import json

import numpy as np
import pytest

from avsn.evaluation.cli import main
from avsn.evaluation.records import FIELDS, save_records
from avsn.evaluation.training_figure import TrainingPointError, load_point, parse_point


def _write_eval(out, windows_by_world: dict[str, int], n: int = 200):
    """An evaluation folder of Active Vision units whose window stays at one index per world; the
    robot stays at the origin with yaw 0 and the goal is 12 deg to its left, so the alignment
    error is |window yaw - 12 deg|."""
    (out / "units").mkdir(parents=True)
    uids = []
    for world, window in windows_by_world.items():
        rec = {k: np.zeros(n, dtype=t) for k, t in FIELDS.items()}
        rec["time_s"] = (np.arange(n) + 1) / 10.0
        rec["ped_dist_m"] = np.full((n, 3), np.inf)
        rec["goal_x"][:], rec["goal_y"][:] = 5.0 * np.cos(np.radians(12)), 5.0 * np.sin(np.radians(12))
        rec["vis_window"][:] = window
        uid = f"active_vision__{world}__s0__k000"
        save_records(out / "units" / f"{uid}.npz", rec)
        meta = {"unit": uid, "condition": "Active Vision", "world": world, "seed": 0, "segment": 0,
                "sim_min_per_wall_min": 1.0, "policy_ms_per_step": 1.0}  # fmt: skip
        (out / "units" / f"{uid}.json").write_text(json.dumps(meta))
        uids.append(uid)
    manifest = {"settings": {"conditions": ["Active Vision"], "worlds": list(windows_by_world)},
                "units": uids, "missing_conditions": {}}  # fmt: skip
    (out / "manifest.json").write_text(json.dumps(manifest))


def test_a_points_histograms_are_its_counts_summed_over_the_worlds(tmp_path):
    _write_eval(tmp_path / "a", {"island": 2, "inspection": 4}, n=200)
    p = load_point("a", tmp_path / "a", "Active Vision", ("island", "inspection"))
    assert p.units == 2
    assert p.window_usage.tolist() == [0, 0, 200, 0, 200]
    # window 2 looks along the robot: error 12 deg, bin 2 (10-15); window 4 at +60 deg: 48 deg, bin 9
    assert p.alignment.sum() == 400 and p.alignment[2] == 200 and p.alignment[9] == 200
    only = load_point("a", tmp_path / "a", "Active Vision", ("inspection",))
    assert only.window_usage.tolist() == [0, 0, 0, 0, 200]


def test_the_figure_is_written_from_every_point(tmp_path, capsys):
    _write_eval(tmp_path / "early", {"inspection": 2})
    _write_eval(tmp_path / "late", {"inspection": 0})
    out = tmp_path / "figs" / "fig6.png"
    points = ["--point", f"early={tmp_path / 'early'}", "--point", f"late={tmp_path / 'late'}"]
    argv = ["training-figure", *points, "--worlds", "inspection", "--out", str(out)]
    assert main(argv) == 0
    assert out.stat().st_size > 5000
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["points"] == {"early": 1, "late": 1}


def test_a_missing_point_is_refused_by_name_before_anything_is_written(tmp_path, capsys):
    _write_eval(tmp_path / "early", {"inspection": 2})
    out = tmp_path / "fig.png"
    for bad, expect in (
        (f"gone={tmp_path / 'nowhere'}", "holds no evaluation"),
        (f"early={tmp_path / 'early'}", "no finished unit of 'Active Vision' in construction"),
        ("no-folder", "expected LABEL=FOLDER"),
    ):
        with pytest.raises(SystemExit) as e:
            main(["training-figure", "--point", bad, "--worlds", "construction", "--out", str(out)])
        assert e.value.code == 2
        assert expect in capsys.readouterr().err
    assert not out.exists()


def test_parse_point():
    assert parse_point(" 2e5 steps = runs/x ") == ("2e5 steps", __import__("pathlib").Path("runs/x"))
    with pytest.raises(TrainingPointError):
        parse_point("=runs/x")
