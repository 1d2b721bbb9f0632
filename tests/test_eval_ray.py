"""The Ray backend of the evaluation: the same records as the local backend, byte for byte; a unit
whose worker is killed is retried and the grid completes; a rerun skips finished units."""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import signal
import sys
from pathlib import Path

import pytest

from avsn.evaluation.cli import main
from avsn.evaluation.runner import EvalSettings, plan_units, run, run_unit, unit_paths

pytest.importorskip("ray")

from avsn.evaluation.backends.local import LocalBackend
from avsn.evaluation.backends.ray_backend import RayBackend

# timing fields of a unit's summary; everything else in it is a function of the unit
TIMING = {"wall_s", "loop_wall_s", "policy_ms_per_step", "sim_min_per_wall_min", "policy_stats"}


def grid(out: Path, seeds=(0, 1)) -> EvalSettings:
    # 2 conditions x 2 seeds x 2 units of 60 steps: 8 units, a few seconds of simulation
    return EvalSettings(str(out), ("Nav2 (forward)", "Nav2 (w/reverse)"), ("island",), 0.2, tuple(seeds),
                        segment_minutes=0.1, workers=2, source="sim")  # fmt: skip


def stored(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((out / "units").glob("*.npz"))}


def summaries(out: Path) -> dict[str, dict]:
    return {
        p.name: {k: v for k, v in json.loads(p.read_text()).items() if k not in TIMING}
        for p in sorted((out / "units").glob("*.json"))
    }


def test_ray_backend_stores_the_local_backends_records_byte_for_byte(tmp_path, ray_local):
    local, on_ray = grid(tmp_path / "local"), grid(tmp_path / "ray")
    run(local, progress=False, backend=LocalBackend(2))
    results = run(on_ray, progress=False, backend=RayBackend())
    units = plan_units(on_ray)[0]
    assert sorted(s["unit"] for s in results) == sorted(u.uid for u in units)
    a, b = stored(tmp_path / "local"), stored(tmp_path / "ray")
    assert sorted(a) == sorted(f"{u.uid}.npz" for u in units)
    assert a == b  # the same bytes, file by file
    assert summaries(tmp_path / "local") == summaries(tmp_path / "ray")
    assert not list((tmp_path / "ray" / "units").glob("*.tmp*"))


def kill_first_attempt(unit, settings, marker: Path):
    """Kills its own Ray worker process the first time it runs the first unit (``marker`` records
    that it did, ``.attempts`` beside it the pid of every attempt); otherwise runs the unit."""
    attempts = marker.with_suffix(".attempts")
    if unit.segment == 0 and unit.seed == 0 and unit.condition == "Nav2 (forward)":
        with open(attempts, "a") as f:
            f.write(f"{os.getpid()}\n")
        if not marker.exists():
            marker.write_text("killed")
            os.kill(os.getpid(), signal.SIGKILL)
    return run_unit(unit, settings)


def test_a_unit_whose_worker_is_killed_is_retried_and_the_grid_completes(tmp_path, ray_local):
    # the task function lives in this test module, which the workers cannot import: ship it by value
    ray_local.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    marker = tmp_path / "kill.marker"
    s = grid(tmp_path / "ray", seeds=(0,))
    backend = RayBackend(max_retries=2, unit_fn=functools.partial(kill_first_attempt, marker=marker))
    results = run(s, progress=False, backend=backend)
    assert marker.read_text() == "killed"
    pids = marker.with_suffix(".attempts").read_text().split()
    assert len(pids) == 2 and pids[0] != pids[1]  # the killed attempt, then a retry in a new worker
    units = plan_units(s)[0]
    assert sorted(s["unit"] for s in results) == sorted(u.uid for u in units)  # none missing, none twice
    assert sorted(p.name for p in (tmp_path / "ray" / "units").iterdir()) == sorted(
        f"{u.uid}{ext}" for u in units for ext in (".json", ".npz")
    )


def test_a_rerun_on_ray_skips_finished_units(tmp_path, ray_local):
    s = grid(tmp_path / "ray", seeds=(0,))
    units = plan_units(s)[0]
    first = run(dataclasses.replace(s, minutes=0.1), progress=False, backend=RayBackend())
    assert sorted(r["unit"] for r in first) == [units[0].uid, units[2].uid]  # segment 0 of both conditions
    before = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "ray" / "units").iterdir()}
    second = run(s, progress=False, backend=RayBackend())
    assert sorted(r["unit"] for r in second) == sorted([units[1].uid, units[3].uid])
    after = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "ray" / "units").iterdir()}
    assert all(after[k] == v for k, v in before.items())  # finished units were not written again
    assert run(s, progress=False, backend=RayBackend()) == []
    assert all(unit_paths(tmp_path / "ray", u)[0].exists() for u in units)


def test_avsn_eval_run_with_the_ray_backend_writes_the_run_folder_and_report(tmp_path, ray_local):
    out = tmp_path / "eval"
    # Active Vision with a checkpoint that is not there: reported missing, shipped or not
    args = ["--conditions", "Nav2 (forward)", "Active Vision", "--worlds", "island", "--minutes", "0.1",
            "--segment-minutes", "0.1", "--source", "sim", "--no-progress",
            "--checkpoint", "Active Vision=/nonexistent/active_vision.pt"]  # fmt: skip
    assert main(["run", "--out", str(out), *args, "--backend", "ray", "--max-retries", "1"]) == 0
    assert sorted(p.name for p in (out / "units").iterdir()) == [
        "nav2_forward__island__s0__k000.json",
        "nav2_forward__island__s0__k000.npz",
    ]
    assert "| Active Vision (ours) | missing |" in (out / "report.md").read_text()
