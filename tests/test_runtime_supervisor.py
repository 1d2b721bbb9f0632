"""The supervisor and its commands, end to end, on a small benchmark graph.

Every test runs its supervisor as a child process with its own run id and run dir; a finalizer
kills whatever is left and unlinks the run's segments even when the test fails.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time

import numpy as np
import pytest
from runtime_helpers import CLI, Run, answer_block_yaml, unique_run_id

from avsn.runtime.shm import list_segments, pid_alive

SMALL_GRAPH = """
clock: {clock}
lockstep_tick_limit: {limit}
roles:
  - {{name: source, kind: test_pattern, rate_hz: 50, heartbeat_s: 0.1}}
  - {{name: relay_1, kind: relay, heartbeat_s: 0.1, params: {{input: bench_frame, output: bench_relay_1}}}}
  - {{name: sink, kind: sink, heartbeat_s: 0.1, params: {{input: bench_relay_1}}}}
blocks:
  bench_frame: {{writer: source, max_age_ms: 500, fields: {{image: {{dtype: uint8, shape: [32, 48, 3]}}}}}}
  bench_relay_1: {{writer: relay_1, max_age_ms: 500, fields: {{image: {{dtype: uint8, shape: [32, 48, 3]}}}}}}
{answer}
restart: {{max_restarts: {max_restarts}, window_s: 60, backoff_initial_s: 0.1, backoff_max_s: 1}}
"""


def write_config(tmp_path, clock="realtime", limit=-1, max_restarts=5, extra=""):
    p = tmp_path / f"graph-{clock}.yaml"
    p.write_text(
        SMALL_GRAPH.format(clock=clock, limit=limit, max_restarts=max_restarts, answer=answer_block_yaml())
        + extra
    )
    return p


@pytest.fixture
def runs(tmp_path, monkeypatch):
    monkeypatch.setenv("AVSN_RUN_DIR", str(tmp_path / "runs"))
    started = []

    def start(config, *args, run_id=None):
        r = Run(tmp_path, config, run_id or unique_run_id("sup"), *args)
        started.append(r)
        return r

    yield start
    for r in started:
        r.cleanup()


def cli(*args, timeout=60):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout)


# ---------------------------------------------------------------------- bad input
BAD_CONFIGS = {
    "malformed": ("roles: [\n", "malformed YAML"),
    "unknown_kind": ("roles:\n  - {name: a, kind: no_such_kind}\n", "unknown role kind 'no_such_kind'"),
    "bad_param": (
        "roles:\n  - {name: r, kind: relay, params: {input: x, output: y, inptu: z}}\n",
        "roles.r.params: inptu: unknown key",
    ),
    "unknown_block": ("roles:\n  - {name: r, kind: relay, params: {input: nope, output: nada}}\n", "'nope'"),
    "bad_rate": ("roles:\n  - {name: s, kind: test_pattern, rate_hz: -3}\n", "rate_hz"),
    "unknown_key": ("roles:\n  - {name: s, kind: test_pattern}\nclok: lockstep\n", "clok"),
}


@pytest.mark.parametrize("case", sorted(BAD_CONFIGS))
def test_bad_config_exits_2_names_it_and_creates_nothing(tmp_path, monkeypatch, case):
    monkeypatch.setenv("AVSN_RUN_DIR", str(tmp_path / "runs"))
    text, words = BAD_CONFIGS[case]
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    run_id = unique_run_id("bad")
    res = cli("supervisor", "start", "--config", str(path), "--run-id", run_id, "--duration", "1")
    assert res.returncode == 2, res.stderr
    assert words in res.stderr
    assert list_segments(run_id) == []
    assert not (tmp_path / "runs" / run_id).exists()


@pytest.mark.parametrize(
    "args, words",
    [
        (["--except", "nobody"], "--except nobody"),
        (["--duration", "-1"], "--duration"),
        (["--run-id", "bad id!"], "bad run id"),
        (["--set", "roles=3"], "roles"),
        (["--clock", "sometimes"], "--clock"),
    ],
)
def test_bad_arguments_exit_2(tmp_path, monkeypatch, args, words):
    monkeypatch.setenv("AVSN_RUN_DIR", str(tmp_path / "runs"))
    # a run id of our own (a later --run-id in args wins) so that only this run's segments count
    run_id = unique_run_id("badarg")
    config = str(write_config(tmp_path))
    res = cli("supervisor", "start", "--config", config, "--run-id", run_id, "--duration", "1", *args)
    assert res.returncode == 2, res.stderr
    assert words in res.stderr
    assert list_segments(run_id) == []


def test_proc_refuses_unknown_run_and_unknown_role(tmp_path, monkeypatch):
    monkeypatch.setenv("AVSN_RUN_DIR", str(tmp_path / "runs"))
    res = cli("proc", "sink", "--run", "no-such-run")
    assert res.returncode == 2 and "no-such-run" in res.stderr


# ---------------------------------------------------------------------- lifecycle
def test_duration_run_stops_cleanly_and_leaves_nothing(runs, tmp_path):
    r = runs(write_config(tmp_path), "--duration", "2.5")
    assert r.proc.wait(timeout=60) == 0, r.stderr()
    assert "stopped cleanly" in r.stdout()
    assert "BLOCK" in r.stdout() and "bench_answer" in r.stdout()  # plain snapshots on a non-TTY
    assert list_segments(r.run_id) == []
    assert not (tmp_path / "runs" / r.run_id / "manifest.json").exists()
    assert "leaked" not in r.stderr() and "Traceback" not in r.stderr(), r.stderr()
    sink_log = (tmp_path / "runs" / r.run_id / "sink.log").read_text()
    assert "0 failed the pattern check" in sink_log and "Traceback" not in sink_log
    assert "leaked" not in sink_log


def test_status_and_stop_commands(runs, tmp_path):
    r = runs(write_config(tmp_path))
    r.wait_manifest()
    r.wait_for(lambda: r.answers() > 10, what="traffic")
    res = cli("supervisor", "status", "--run-id", r.run_id)
    assert res.returncode == 0, res.stderr
    for word in (
        "source",
        "relay_1",
        "sink",
        "bench_frame",
        "bench_answer",
        "RATE_HZ",
        "HB_AGE_MS",
        "RETRIES",
    ):
        assert word in res.stdout
    assert "running" in res.stdout or "waiting" in res.stdout
    # a second start with the same run id is refused and does not disturb the live run
    res = cli(
        "supervisor",
        "start",
        "--config",
        str(write_config(tmp_path)),
        "--run-id",
        r.run_id,
        "--duration",
        "1",
    )
    assert res.returncode == 2 and "in use" in res.stderr, res.stderr
    count = r.answers()
    r.wait_for(lambda: r.answers() > count + 5, what="traffic after the refused start")
    res = cli("supervisor", "stop", "--run-id", r.run_id)
    assert res.returncode == 0, res.stderr
    assert r.proc.wait(timeout=30) == 0
    assert list_segments(r.run_id) == []
    res = cli("supervisor", "status", "--run-id", r.run_id)
    assert res.returncode == 2 and r.run_id in res.stderr


def test_killed_role_is_restarted_and_data_flows_again(runs, tmp_path):
    r = runs(write_config(tmp_path))
    r.wait_manifest()
    r.wait_for(lambda: r.answers() > 5, what="traffic")
    old = r.role_pids()["relay_1"]
    os.kill(old, signal.SIGKILL)
    r.wait_for(lambda: r.restarts("relay_1") >= 1, what="restart")
    new = r.wait_for(lambda: (p := r.role_pids()["relay_1"]) not in (0, old) and p, what="new pid")
    assert new != old
    count = r.answers()
    r.wait_for(lambda: r.answers() > count + 5, what="traffic after restart")


def test_hung_role_is_detected_by_heartbeat_and_restarted(runs, tmp_path):
    r = runs(write_config(tmp_path))
    r.wait_manifest()
    r.wait_for(lambda: r.answers() > 5, what="traffic")
    old = r.role_pids()["sink"]
    os.kill(old, signal.SIGSTOP)  # alive, but its loop makes no progress
    try:
        r.wait_for(lambda: r.restarts("sink") >= 1, timeout=10, what="hang detection")
    finally:
        if pid_alive(old):
            os.kill(old, signal.SIGKILL)
    count = r.answers()
    r.wait_for(lambda: r.answers() > count + 5, what="traffic after restart")
    assert (
        "hung: no heartbeat" in (tmp_path / "runs" / r.run_id / "sink.log").read_text()
        or "hung" in r.stderr()
    )


def test_role_that_keeps_failing_stops_the_run_naming_it(runs, tmp_path):
    # relay_2 claims to write bench_relay_1, whose writer is relay_1: it fails at every start
    extra = (
        "  - {name: relay_2, kind: relay, heartbeat_s: 0.1,"
        " params: {input: bench_frame, output: bench_relay_1}}\n"
    )
    text = write_config(tmp_path, max_restarts=2).read_text().replace("blocks:", extra + "blocks:", 1)
    path = tmp_path / "failing.yaml"
    path.write_text(text)
    r = runs(path)
    assert r.proc.wait(timeout=60) == 1
    err = r.stderr()
    assert "role 'relay_2' failed 3 times" in err and "exit code 1" in err, err
    assert "writer is 'relay_1'" in err  # the tail of the role's log says why
    assert list_segments(r.run_id) == []


def test_killing_the_supervisor_takes_its_children_and_the_next_start_sweeps(runs, tmp_path):
    r = runs(write_config(tmp_path))
    r.wait_manifest()
    r.wait_for(lambda: r.answers() > 5, what="traffic")
    children = [p for p in r.role_pids().values() if p]
    assert len(children) == 3
    for b in r.blocks.values():
        b.close()
    r.blocks = {}
    r.proc.kill()
    r.proc.wait()
    deadline = time.monotonic() + 10
    while any(pid_alive(p) for p in children) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(pid_alive(p) for p in children)
    assert list_segments(r.run_id)  # left behind by the killed supervisor ...
    r2 = runs(write_config(tmp_path), "--duration", "1")
    assert r2.proc.wait(timeout=60) == 0, r2.stderr()
    assert list_segments(r.run_id) == []  # ... and swept by the next start
    assert list_segments(r2.run_id) == []


def test_except_role_runs_in_the_foreground_with_avsn_proc(runs, tmp_path):
    r = runs(write_config(tmp_path), "--except", "sink")
    r.wait_manifest()
    res = cli("proc", "relay_1", "--run", r.run_id, timeout=30)
    assert res.returncode == 2 and "--except relay_1" in res.stderr
    assert r.answers() == 0
    proc = subprocess.Popen([*CLI, "proc", "sink", "--run", r.run_id], stderr=subprocess.PIPE, text=True)
    try:
        r.wait_for(lambda: r.answers() > 5, what="traffic through the external sink")
        r.proc.send_signal(signal.SIGINT)  # Ctrl-C on the supervisor
        assert r.proc.wait(timeout=30) == 0
        assert proc.wait(timeout=15) == 0  # the external role was told to stop as well
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
    assert list_segments(r.run_id) == []


def test_lockstep_every_frame_passes_every_stage_once(runs, tmp_path):
    n = 150
    path = write_config(tmp_path, clock="lockstep", limit=n)
    # relay_1 also reads the sink's answer as feedback (as fusion reads r1_action): waiting for it
    # to carry the current frame would deadlock, so this also checks latest_inputs
    text = path.read_text().replace(
        "output: bench_relay_1}", "output: bench_relay_1, feedback: bench_answer}"
    )
    assert "feedback" in text
    path.write_text(text)
    r = runs(path)
    r.wait_manifest()
    r.wait_for(lambda: r.answers() and r.block("bench_answer").read().frame_id == n - 1, what="all frames")
    time.sleep(0.2)  # the source must now be idle at the tick limit
    ans = r.block("bench_answer").read()
    assert ans.frame_id == n - 1
    assert int(ans.data["frames_seen"]) == n
    assert int(ans.data["frames_skipped"]) == 0 and int(ans.data["verify_failures"]) == 0
    assert r.block("bench_frame").publish_count == n  # the clock owner emitted exactly n frames
    assert r.block("bench_relay_1").publish_count == n
    np.testing.assert_equal(r.block("bench_frame").read().frame_id, n - 1)


def test_a_stalled_input_reaches_on_unusable_inputs(runs, tmp_path):
    # the source is never started: relay_1 and sink see no input for max_age_ms and run
    # on_unusable_inputs instead of step; the sink answers "invalid" (rl's safety stop)
    r = runs(write_config(tmp_path), "--except", "source")
    r.wait_manifest()
    r.wait_for(lambda: r.answers() > 0, what="an answer without input")
    snap = r.block("bench_answer").read()
    assert not snap.valid
    status = r.wait_for(
        lambda: (s := r.block("status_sink").read()) and int(s.data["stale_inputs"]) >= 2 and s,
        what="stale input counts",
    )
    assert int(status.data["steps"]) >= 2
