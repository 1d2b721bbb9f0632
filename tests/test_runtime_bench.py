"""avsn-bench-latency: a smoke run of its parts (no timing assertions: figures are in docs)."""

from __future__ import annotations

import sys

import pytest

from avsn.benchmarks.latency import cli, pairs, payloads, report, stages
from avsn.runtime.shm import list_segments


def test_payload_sizes_match_the_layout():
    specs = payloads.payload_specs()
    assert specs["64B"].payload_bytes == 64
    assert specs["r1_observation"].payload_bytes == 96 * 96 * 3 + 192 * 4 + 4 + 12 + 8 + 8 + 1
    assert specs["fisheye_frame"].payload_bytes >= 640 * 640 * (3 + 4 + 1)
    assert specs["8MiB"].payload_bytes == 8 * 2**20


@pytest.mark.parametrize("transport, wait", [("blocks", "futex"), ("blocks", "yield"), ("pipe", "blocking")])
def test_ping_pong_measures_one_way_below_round_trip(transport, wait):
    spec = payloads.payload_specs()["r1_observation"]
    run_id = f"benchtest{transport}{wait}"
    r = pairs.run_pair(transport, "r1_observation", spec, 60, "back-to-back", 1000, wait, run_id)
    assert r["n"] == 60 and r["bytes"] == spec.payload_bytes
    ow, rtt = r["one_way_us"], r["rtt_us"]
    assert 0 < ow["p50"] <= ow["p99"] <= ow["max"]
    assert ow["p50"] < rtt["p50"]  # the echo cannot come back before the ping arrived
    assert list_segments(run_id) == []


def test_missing_bench_extra_is_reported_as_skipped(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "iceoryx2", None)  # import iceoryx2 -> ImportError
    monkeypatch.setitem(sys.modules, "zmq", None)
    code = cli.main(
        ["--sections", "pairs", "--transports", "blocks,iceoryx2,zmq", "--payloads", "64B",
         "--schedules", "back-to-back", "-n", "40", "--waits", "yield"]
    )  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0
    assert "skipped iceoryx2: not installed" in out and "skipped zmq: not installed" in out
    assert "blocks" in out and "64B" in out


def test_copy_cost_compares_against_two_copies():
    c = stages.copy_cost(reps=5, run_id="benchtestcopy")
    assert c["bytes"] == payloads.payload_specs()["fisheye_frame"].payload_bytes
    assert c["write_read_us"] > 0 and c["two_copyto_us"] > 0
    assert list_segments("benchtestcopy") == []


def test_unknown_transport_is_a_usage_error(capsys):
    assert cli.main(["--transports", "carrier_pigeon"]) == 2
    assert "carrier_pigeon" in capsys.readouterr().err


def _row(transport, wait, p50, p99, **extra):
    return {"transport": transport, "payload": "r1_observation", "schedule": "paced", "wait": wait,
            "one_way_us": {"p50": p50, "p99": p99}, "receiver_cpu": 0.02, **extra}  # fmt: skip


def test_summary_says_under_which_load_it_was_measured():
    rows = [_row("queue", "blocking", 300.0, 4000.0), _row("blocks", "futex", 100.0, 1500.0)]
    loaded = {"pairs": rows, "load": {"cpus": 2, "before": 4.0, "after": 6.0, "busy_processes": 0}}
    lines = report.targets(loaded)
    assert lines[0].startswith("load: average 4.0 at start, 6.0 at end, on 2 cpus")
    assert "BUSY before the run" in lines[0] and "only ratios between rows of this run" in lines[0]
    assert "[futex, fair]: blocks p50 100 us vs Queue [fair] 300 us" in lines[1]
    assert "met; blocks p99 1500 us" in lines[1]
    quiet = {"pairs": rows, "load": {"cpus": 2, "before": 0.2, "after": 0.3, "busy_processes": 0}}
    lines = report.targets(quiet)
    assert "quiet before the run" in lines[0]
    assert "Queue / blocks p50 = 300 / 100 us = 3.0x (quiet-machine target >= 10x): NOT met" in lines[1]


def test_summary_compares_each_scheduling_policy_with_queue_under_the_same_or_the_fair_one():
    rows = [
        _row("queue", "blocking", 300.0, 4000.0),  # rows of a JSON written before --scheds: fair
        _row("queue", "blocking", 200.0, 900.0, scheduling="nice -5"),
        _row("blocks", "futex", 100.0, 4000.0, scheduling="fair"),
        _row("blocks", "futex", 250.0, 1900.0, scheduling="nice -5"),
        _row("blocks", "futex", 120.0, 400.0, scheduling="fifo 10"),
    ]
    load = {"cpus": 2, "before": 1.5, "after": 2.0, "busy_processes": 4}
    lines = [ln for ln in report.targets({"pairs": rows, "load": load}) if "p99" in ln]
    assert lines == [
        "r1_observation paced one-way [futex, fair]: blocks p50 100 us vs Queue [fair] 300 us (under load, "
        "target: below Queue's): met; blocks p99 4000 us (target < 2000 us): NOT met",
        "r1_observation paced one-way [futex, fifo 10]: blocks p50 120 us vs Queue [fair] 300 us (under "
        "load, target: below Queue's): met; blocks p99 400 us (target < 2000 us): met",
        "r1_observation paced one-way [futex, nice -5]: blocks p50 250 us vs Queue [nice -5] 200 us (under "
        "load, target: below Queue's): NOT met; blocks p99 1900 us (target < 2000 us): met",
    ]
    pairs = [dict(r, bytes=1, n=1, rate_hz=500, rtt_us={}) for r in rows]
    table = report.render({"machine": "m", "pairs": pairs, "skipped": {}})
    assert "fifo 10" in table and "SCHED" in table
