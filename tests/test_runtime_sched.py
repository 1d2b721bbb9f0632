"""A role's scheduling policy (runtime/sched.py): set on its process, refused up front when this
process may not set it, and the benchmark's ``--scheds`` parsing."""

from __future__ import annotations

import logging
import os
import resource

import pytest
from runtime_helpers import Run, answer_block_yaml, unique_run_id

from avsn.benchmarks.latency.pairs import parse_scheduling
from avsn.config import ConfigError
from avsn.runtime import sched
from avsn.runtime.cli import override, supervisor_main
from avsn.runtime.run_config import load_run_config
from avsn.runtime.shm import list_segments

GRAPH = """
roles:
  - {{name: source, kind: test_pattern, rate_hz: 50, heartbeat_s: 0.1}}
  - {{name: sink, kind: sink, heartbeat_s: 0.1, params: {{input: bench_frame}}, scheduling: {scheduling}}}
blocks:
  bench_frame: {{writer: source, max_age_ms: 500, fields: {{image: {{dtype: uint8, shape: [8, 8, 3]}}}}}}
{answer}
"""


@pytest.fixture(autouse=True)
def restore_logging():
    """supervisor_main in this process configures the root logger (onto capsys' stderr): undo it."""
    root = logging.getLogger()
    handlers, level = root.handlers[:], root.level
    yield
    root.handlers[:] = handlers
    root.setLevel(level)


def write_graph(tmp_path, scheduling: str):
    p = tmp_path / "graph.yaml"
    p.write_text(GRAPH.format(scheduling=scheduling, answer=answer_block_yaml()))
    return p


def no_privilege(monkeypatch):
    """This process as an unprivileged user without raised limits would be."""
    monkeypatch.setattr(sched, "has_cap_sys_nice", lambda: False)
    monkeypatch.setattr(resource, "getrlimit", lambda which: (0, 0))


def run_and_inspect(tmp_path, monkeypatch, scheduling: str, inspect):
    monkeypatch.setenv("AVSN_RUN_DIR", str(tmp_path / "runs"))
    run = Run(tmp_path, write_graph(tmp_path, scheduling), unique_run_id("sched"), "--duration", "20")
    try:
        run.wait_manifest()
        run.wait_for(lambda: run.answers() > 0, what="the sink's first answer")  # it is past setup
        pids = run.role_pids()
        return inspect(pids["sink"]), inspect(pids["source"])
    finally:
        run.cleanup()


def test_a_role_runs_at_the_nice_value_it_asks_for_and_the_others_stay_fair(tmp_path, monkeypatch):
    # raising the nice value needs no privilege, so this runs for every user
    sink, source = run_and_inspect(
        tmp_path, monkeypatch, "{policy: nice, nice: 7}", lambda pid: os.getpriority(os.PRIO_PROCESS, pid)
    )
    assert (sink, source) == (7, os.getpriority(os.PRIO_PROCESS, 0))


@pytest.mark.skipif(sched.permission_problem(sched.Scheduling("fifo")) is not None, reason="no CAP_SYS_NICE")
def test_a_role_runs_under_sched_fifo_when_permitted(tmp_path, monkeypatch):
    sink, source = run_and_inspect(
        tmp_path,
        monkeypatch,
        "{policy: fifo, fifo_priority: 3}",
        lambda pid: (os.sched_getscheduler(pid), os.sched_getparam(pid).sched_priority),
    )
    assert sink == (os.SCHED_FIFO, 3)
    assert source == (os.SCHED_OTHER, 0)


@pytest.mark.parametrize(
    "scheduling, words",
    [
        ("{policy: fifo}", ["roles.sink.scheduling.policy", "RLIMIT_RTPRIO >= 10 (it is 0)"]),
        ("{policy: nice, nice: -5}", ["roles.sink.scheduling.policy", "nice -5 needs", "RLIMIT_NICE >= 25"]),
    ],
)
def test_a_policy_this_process_may_not_set_exits_2_before_anything_exists(
    tmp_path, monkeypatch, capsys, scheduling, words
):
    monkeypatch.setenv("AVSN_RUN_DIR", str(tmp_path / "runs"))
    no_privilege(monkeypatch)
    run_id = unique_run_id("noperm")
    code = supervisor_main(
        ["start", "--config", str(write_graph(tmp_path, scheduling)), "--run-id", run_id, "--no-live"]
    )
    err = capsys.readouterr().err
    assert code == 2, err
    for w in words:
        assert w in err
    assert list_segments(run_id) == []
    assert not (tmp_path / "runs" / run_id).exists()


def test_permission_follows_the_limits(monkeypatch):
    no_privilege(monkeypatch)
    assert sched.permission_problem(sched.FAIR) is None
    gentler = min(19, os.getpriority(os.PRIO_PROCESS, 0) + 5)  # the suite may itself run niced
    assert sched.permission_problem(sched.Scheduling("nice", nice=gentler)) is None  # up is always allowed
    limits = {resource.RLIMIT_RTPRIO: (20, 20), resource.RLIMIT_NICE: (30, 30)}  # rtprio 20, nice -10
    monkeypatch.setattr(resource, "getrlimit", lambda which: limits.get(which, (0, 0)))
    assert sched.permission_problem(sched.Scheduling("fifo", fifo_priority=20)) is None
    assert "RLIMIT_RTPRIO >= 21" in sched.permission_problem(sched.Scheduling("fifo", fifo_priority=21))
    assert sched.permission_problem(sched.Scheduling("nice", nice=-10)) is None
    assert "RLIMIT_NICE >= 31" in sched.permission_problem(sched.Scheduling("nice", nice=-11))


@pytest.mark.parametrize(
    "sets, words",
    [
        (["roles.rl.scheduling.policy=realtime"], "scheduling.policy: expected one of"),
        (["roles.rl.scheduling.nice=-21"], "nice must be in -20..19"),
        (["roles.rl.scheduling.fifo_priority=0"], "fifo_priority must be in 1..99"),
        (["roles.rl.scheduling.policy=fifo", "roles.rl.wait=spin"], "fifo with wait spin"),
    ],
)
def test_bad_scheduling_in_the_run_config_names_the_key(sets, words):
    with pytest.raises(ConfigError, match=words):
        override(load_run_config(None), sets)


def test_benchmark_scheds_parse():
    assert parse_scheduling("fair") == sched.FAIR
    assert parse_scheduling("nice") == sched.Scheduling("nice", nice=-5)
    assert parse_scheduling("nice:-12") == sched.Scheduling("nice", nice=-12)
    assert parse_scheduling("fifo:20").describe() == "fifo 20"
    for bad in ("rt", "fair:3", "fifo:x", "nice:-40"):
        with pytest.raises(ValueError):
            parse_scheduling(bad)


def test_a_bad_memtrace_setting_exits_2_before_anything_exists(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("AVSN_RUN_DIR", str(tmp_path / "runs"))
    monkeypatch.setenv("AVSN_MEMTRACE", "soon")
    run_id = unique_run_id("memtrace")
    code = supervisor_main(["start", "--config", str(write_graph(tmp_path, "{}")), "--run-id", run_id])
    assert code == 2
    assert "AVSN_MEMTRACE must be a number of seconds > 0" in capsys.readouterr().err
    assert list_segments(run_id) == [] and not (tmp_path / "runs" / run_id).exists()
