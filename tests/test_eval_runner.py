"""The runner: the plan, missing conditions, a resume after being killed, and the report."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from avsn.evaluation.cli import main
from avsn.evaluation.records import load_records
from avsn.evaluation.runner import EvalSettings, plan_units, run_unit, unit_paths
from avsn.runtime import semaphores

# Active Vision with a checkpoint that is not there: a learned condition the report lists as missing,
# whether or not the package ships its policy
ARGS = ["--conditions", "Nav2 (forward)", "Active Vision", "--worlds", "island", "--minutes", "0.8",
        "--segment-minutes", "0.2", "--workers", "1", "--source", "sim", "--no-progress",
        "--checkpoint", "Active Vision=/nonexistent/active_vision.pt"]  # fmt: skip


def test_plan_names_units_and_reports_missing_conditions(tmp_path, monkeypatch):
    from avsn.agent import shipped

    # a package without the Attention file (every learned condition ships now): the plan says so
    monkeypatch.setitem(shipped.SHIPPED, "Attention", ("absent.pt", "configs/curriculum_attention.yaml"))
    s = EvalSettings(str(tmp_path), ("Nav2 (forward)", "Attention"), ("island", "inspection"), 25.0, (0, 1))
    units, missing = plan_units(s)
    assert len(units) == 2 * 2 * 3  # worlds x seeds x segments (10 + 10 + 5 minutes)
    assert [u.steps for u in units[:3]] == [6000, 6000, 3000]
    assert units[0].uid == "nav2_forward__island__s0__k000" and units[4].episode_seed == 1001
    assert set(missing) == {"Attention"} and "attention model" in missing["Attention"]


def test_runner_resumes_after_being_killed(tmp_path):
    out = tmp_path / "eval"
    cmd = [sys.executable, "-m", "avsn.evaluation.cli", "run", "--out", str(out), *ARGS]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    units = out / "units"
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and len(list(units.glob("*.json"))) < 1:
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    done_before = {p.name: p.stat().st_mtime_ns for p in units.glob("*.npz")}
    assert 1 <= len(done_before) < 4, "the runner should have been killed mid-way"
    assert not (out / "report.md").exists()
    # killpg took the resource tracker too: the pool's named semaphores are left, recorded ...
    left = json.loads((semaphores.records_dir() / f"{proc.pid}.json").read_text())["names"]
    assert len(left) == 9 and all(Path(f"/dev/shm/sem.{n.lstrip('/')}").exists() for n in left)

    assert main(["run", "--out", str(out), *ARGS]) == 0
    assert not any(Path(f"/dev/shm/sem.{n.lstrip('/')}").exists() for n in left)  # ... swept by the rerun
    after = {p.name: p.stat().st_mtime_ns for p in units.glob("*.npz")}
    assert len(after) == 4
    assert all(after[k] == v for k, v in done_before.items())  # finished units were not recomputed
    assert not list(units.glob("*.tmp*"))

    # a unit computed before the kill equals the same unit computed afresh (deterministic)
    manifest = json.loads((out / "manifest.json").read_text())
    s = EvalSettings(**{**manifest["settings"], "out_dir": str(tmp_path / "fresh")})
    first = next(u for u in plan_units(s)[0] if f"{u.uid}.npz" in done_before)
    run_unit(first, s)
    a = load_records(unit_paths(out, first)[0])
    b = load_records(unit_paths(Path(s.out_dir), first)[0])
    for k in a:
        assert np.array_equal(a[k], b[k]), k

    report = (out / "report.md").read_text()
    assert "| Active Vision (ours) | missing |" in report
    t1 = (out / "table1.csv").read_text().splitlines()
    assert t1[0].startswith("world,condition,status")
    assert any(line.startswith("island,Nav2 (forward),complete") for line in t1)
    for png in ("window_usage.png", "goal_alignment.png", "distance_distributions.png"):
        assert (out / png).stat().st_size > 1000


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def test_sigterm_stops_the_run_and_its_workers(tmp_path):
    # SIGTERM to the parent alone (as a scheduler or `kill PID` sends it): it must not leave its
    # pool workers running on as orphans; it says where it stopped, and a rerun resumes
    out = tmp_path / "eval"
    args = [a if a != "0.8" else "3.0" for a in ARGS]  # 15 units: far more than run before the signal
    cmd = [sys.executable, "-m", "avsn.evaluation.cli", "run", "--out", str(out), *args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)  # fmt: skip
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and not list((out / "units").glob("*.json")):
            time.sleep(0.05)
        proc.send_signal(signal.SIGTERM)
        text, _ = proc.communicate(timeout=30)
        deadline = time.monotonic() + 10
        while _group_alive(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        orphans = _group_alive(proc.pid)
    finally:
        if _group_alive(proc.pid):
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, text
    assert "stopped by SIGTERM" in text and "rerun the same command to resume" in text
    assert not orphans, "a worker of the stopped run is still running"
    assert 1 <= len(list((out / "units").glob("*.npz"))) < 15


def test_unknown_condition_is_refused(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--out", "unused", "--conditions", "Nav3"])
    assert "unknown condition" in capsys.readouterr().err


def test_a_condition_that_cannot_be_built_is_reported_missing(tmp_path):
    from avsn.evaluation.runner import run

    ckpt = str(tmp_path / "no_such_checkpoint.pt")
    s = EvalSettings(str(tmp_path), ("Attention",), ("island",), 0.1, (0,), segment_minutes=0.1,
                     source="sim", checkpoints=(("Attention", ckpt),))  # fmt: skip
    assert run(s, progress=False) == []
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert "could not be built" in manifest["missing_conditions"]["Attention"]
    assert not (tmp_path / "units").exists()  # nothing was stored for it


def test_a_bug_in_a_conditions_arguments_fails_the_run_loudly(tmp_path, monkeypatch):
    """Only named failures (checkpoint missing, resource unavailable) make a condition missing;
    a policy given an argument it does not take is a bug and must not become a 'missing' cell."""
    from avsn.evaluation import units as runner
    from avsn.evaluation.conditions import Condition

    broken = Condition("Nav2 (forward)", "nav2", policy_kwargs={"no_such_argument": 1})
    monkeypatch.setattr(runner, "get_condition", lambda name, checkpoint=None: broken)
    s = EvalSettings(str(tmp_path), ("Nav2 (forward)",), ("island",), 0.1, (0,), segment_minutes=0.1,
                     source="sim")  # fmt: skip
    unit = plan_units(s)[0][0]
    with pytest.raises(TypeError, match="no_such_argument"):
        run_unit(unit, s)


def test_a_missing_checkpoint_is_a_named_failure_reported_as_missing(tmp_path):
    s = EvalSettings(str(tmp_path), ("Attention",), ("island",), 0.1, (0,), segment_minutes=0.1,
                     source="sim", checkpoints=(("Attention", str(tmp_path / "absent.pt")),))  # fmt: skip
    out = run_unit(plan_units(s)[0][0], s)
    assert out["condition"] == "Attention" and out["error"].startswith("FileNotFoundError")


def test_a_learned_conditions_unit_is_the_same_whatever_ran_before_it(tmp_path):
    """The dreamer policy samples; its draws come from a generator seeded with the unit's episode
    seed, so a unit does not depend on torch's global generator (what its worker ran before)."""
    import torch

    from avsn.agent.shipped import shipped_policy
    from avsn.errors import Unavailable

    try:
        shipped_policy("Active Vision")
    except Unavailable:
        pytest.skip("no Active Vision policy ships")
    runs = []
    for i, global_seed in enumerate((1, 2)):
        s = EvalSettings(str(tmp_path / f"r{i}"), ("Active Vision",), ("inspection",), 0.05, (3,))
        (unit,), missing = plan_units(s)
        assert not missing and unit.steps == 30
        torch.manual_seed(global_seed)  # what an earlier unit in the same worker leaves behind
        summary = run_unit(unit, s)
        assert "error" not in summary, summary
        runs.append(load_records(unit_paths(Path(s.out_dir), unit)[0]))
    a, b = runs
    assert set(a) == set(b) and len(np.unique(a["angular_radps"])) > 1  # the policy acted, and varied
    for k in a:
        assert np.array_equal(a[k], b[k]), k
