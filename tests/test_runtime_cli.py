"""The commands as a user meets them: bad input refused up front, exit codes, clean, help."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys

import pytest
from runtime_helpers import CLI, Run, unique_run_id
from test_runtime_supervisor import write_config

from avsn.runtime.shm import list_segments


def cli(*args, timeout=120, env=None):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout, env=env)


@pytest.fixture
def run_dir(tmp_path, monkeypatch):
    d = tmp_path / "runs"
    monkeypatch.setenv("AVSN_RUN_DIR", str(d))
    return d


@pytest.mark.parametrize(
    "override, words",
    [
        ("roles.rl.params.policy=nav3", "roles.rl.params.policy: unknown policy 'nav3' (known: "),
        ("roles.sim.params.world=atlantis", "roles.sim.params.world: unknown world 'atlantis' (known: "),
        ("roles.fusion.params.detector=yolo9", "roles.fusion.params.detector: unknown detector 'yolo9'"),
        ("roles.fusion.params.depth=lidar", "roles.fusion.params.depth: unknown depth source 'lidar'"),
        ("roles.attention_inference.params.detector=eyes", "attention_inference.params.detector: unknown"),
    ],
)
def test_bad_role_params_of_the_default_run_exit_2_before_anything_exists(run_dir, override, words):
    run_id = unique_run_id("val")
    res = cli("supervisor", "start", "--run-id", run_id, "--duration", "5", "--set", override)
    assert res.returncode == 2, res.stderr
    assert words in res.stderr, res.stderr
    assert "nav2" in res.stderr if "policy" in override else True  # the known names are listed
    assert list_segments(run_id) == []
    assert not (run_dir / run_id).exists()


def test_a_missing_weights_file_exits_2_naming_its_key(tmp_path, run_dir):
    from avsn.runtime.run_config import default_run_config_path

    text = default_run_config_path().read_text()
    old = "params: {detector: auto, model_period_s: 0.2, seed: 0}"
    assert old in text
    config = tmp_path / "run.yaml"
    config.write_text(text.replace(old, "params: {detector: auto, weights: /nonexistent/attention.pt}"))
    run_id = unique_run_id("val")
    res = cli("supervisor", "start", "--config", str(config), "--run-id", run_id, "--duration", "5")
    assert res.returncode == 2, res.stderr
    words = "roles.attention_inference.params.weights: attention weights '/nonexistent/attention.pt'"
    assert words in res.stderr, res.stderr
    assert list_segments(run_id) == [] and not (run_dir / run_id).exists()


def test_a_role_that_failed_makes_a_duration_run_exit_1(tmp_path, run_dir):
    r = Run(tmp_path, write_config(tmp_path), unique_run_id("fail"), "--duration", "4")
    try:
        r.wait_manifest()
        r.wait_for(lambda: r.answers() > 5, what="traffic")
        os.kill(r.role_pids()["relay_1"], signal.SIGKILL)  # restarted, and the run goes on
        assert r.proc.wait(timeout=60) == 1, r.stdout()
        err = r.stderr()
        assert "role 'relay_1' failed 1 time(s) (last: killed by SIGKILL)" in err, err
        assert f"log: {run_dir / r.run_id / 'relay_1.log'}" in err
        assert "stopped cleanly" not in r.stdout()
        assert "frames: source" in r.stdout()  # the frame total and rate, at the end of every run
        record = json.loads((run_dir / r.run_id / "run.json").read_text())
        assert record["outcome"] == "failed"
    finally:
        r.cleanup()


def test_avsn_proc_exits_non_zero_when_its_supervisor_is_killed(tmp_path, run_dir):
    r = Run(tmp_path, write_config(tmp_path), unique_run_id("orph"), "--except", "sink")
    proc = None
    try:
        r.wait_manifest()
        proc = subprocess.Popen([*CLI, "proc", "sink", "--run", r.run_id], stderr=subprocess.PIPE, text=True)
        r.wait_for(lambda: r.answers() > 5, what="traffic through the external sink")
        r.proc.kill()  # SIGKILL: nobody tells the external role
        r.proc.wait()
        assert proc.wait(timeout=30) == 3
        assert "is gone" in proc.stderr.read()
        again = cli("proc", "sink", "--run", r.run_id)
        assert again.returncode == 2 and "is not live" in again.stderr
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        r.cleanup()


def _record(d, outcome=None, uid=None, host=None):
    d.mkdir(parents=True)
    rec = {"owner_uid": os.getuid() if uid is None else uid, "host": host or socket.gethostname(),
           "supervisor_pid": 2**22 + 4321}  # fmt: skip
    if outcome:
        rec["outcome"] = outcome
    (d / "run.json").write_text(json.dumps(rec))
    (d / "rl.log").write_text("Traceback: the log an error message pointed to\n")


def test_clean_removes_only_dirs_of_our_runs_that_ended_clean(run_dir):
    _record(run_dir / "ours-clean", "clean")
    _record(run_dir / "ours-failed", "failed")
    _record(run_dir / "ours-killed")  # the supervisor was SIGKILLed: no outcome
    _record(run_dir / "other-user", "clean", uid=os.getuid() + 1)
    _record(run_dir / "other-host", "clean", host="elsewhere")
    (run_dir / "another-tool").mkdir()
    (run_dir / "another-tool" / "notes.txt").write_text("not a run of ours")
    res = cli("supervisor", "clean")
    assert res.returncode == 0, res.stderr
    left = sorted(p.name for p in run_dir.iterdir())
    assert left == ["another-tool", "other-host", "other-user", "ours-failed", "ours-killed"]
    assert (run_dir / "ours-failed" / "rl.log").exists()
    assert f"removed run dir {run_dir / 'ours-clean'}" in res.stdout
    assert f"kept run dir {run_dir / 'ours-failed'}" in res.stdout
    assert "left 3 dir(s)" in res.stdout


def test_a_clean_run_is_recorded_and_then_cleaned(tmp_path, run_dir):
    r = Run(tmp_path, write_config(tmp_path), unique_run_id("cln"), "--duration", "1.5")
    try:
        assert r.proc.wait(timeout=60) == 0, r.stderr()
        assert json.loads((run_dir / r.run_id / "run.json").read_text())["outcome"] == "clean"
        res = cli("supervisor", "clean")
        assert f"removed run dir {run_dir / r.run_id}" in res.stdout
        assert not (run_dir / r.run_id).exists()
    finally:
        r.cleanup()


def test_status_and_stop_without_a_live_run_exit_2(run_dir):
    for command in ("status", "stop"):
        res = cli("supervisor", command)
        assert res.returncode == 2 and "no live run" in res.stderr


@pytest.mark.parametrize(
    "argv, words",
    [
        (["supervisor", "stop", "--help"], "(default: 30.0)"),
        (["supervisor", "start", "--help"], "exit codes:"),
        (["supervisor", "status", "--help"], "STALE counts"),
        (["proc", "--help"], "3  avsn-proc only"),
    ],
)
def test_help_shows_defaults_exit_codes_and_the_status_legend(argv, words):
    res = cli(*argv)
    assert res.returncode == 0 and words in res.stdout, res.stdout


def test_other_commands_show_their_defaults():
    for module, words in (
        ("avsn.benchmarks.latency.cli", "(default: futex)"),
        ("avsn.benchmarks.soak", "(default: 60.0)"),
        ("avsn.sim.cli", "(default: inspection)"),
    ):
        argv = [sys.executable, "-m", module, *(["view"] if module.endswith("sim.cli") else []), "--help"]
        res = subprocess.run(argv, capture_output=True, text=True, timeout=60)
        assert res.returncode == 0 and words in res.stdout, res.stdout


def test_no_command_prints_the_pybullet_banner():
    code = "import avsn.sim.simulator, avsn.sim.scene, avsn.sim.sensors, avsn.sim.render_cost"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert "pybullet build time" not in res.stdout + res.stderr


def test_several_live_runs_without_run_id_exit_2(run_dir):
    for run_id in ("one", "two"):  # manifests naming a live supervisor (this test's own pid)
        (run_dir / run_id).mkdir(parents=True)
        (run_dir / run_id / "manifest.json").write_text(
            json.dumps({"run_id": run_id, "supervisor_pid": os.getpid()})
        )
    for command in ("status", "stop"):
        res = cli("supervisor", command)
        assert res.returncode == 2 and "several live runs (one, two); pick one with --run-id" in res.stderr
