"""avsn-bench-latency: a smoke run of its parts (no timing assertions: figures are in docs)."""

from __future__ import annotations

import sys

import pytest

from avsn.runtime import bench_latency as bl
from avsn.runtime.shm import list_segments


def test_payload_sizes_match_the_layout():
    specs = bl.payload_specs()
    assert specs["64B"].payload_bytes == 64
    assert specs["r1_observation"].payload_bytes == 96 * 96 * 3 + 192 * 4 + 4 + 12 + 8 + 8 + 1
    assert specs["fisheye_frame"].payload_bytes >= 640 * 640 * (3 + 4 + 1)
    assert specs["8MiB"].payload_bytes == 8 * 2**20


@pytest.mark.parametrize("transport", ["blocks", "pipe"])
def test_ping_pong_measures_one_way_below_round_trip(transport):
    spec = bl.payload_specs()["r1_observation"]
    run_id = f"benchtest{transport}"
    r = bl.run_pair(transport, "r1_observation", spec, 60, "back-to-back", 1000, "yield", run_id)
    assert r["n"] == 60 and r["bytes"] == spec.payload_bytes
    ow, rtt = r["one_way_us"], r["rtt_us"]
    assert 0 < ow["p50"] <= ow["p99"] <= ow["max"]
    assert ow["p50"] < rtt["p50"]  # the echo cannot come back before the ping arrived
    assert list_segments(run_id) == []


def test_missing_bench_extra_is_reported_as_skipped(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "iceoryx2", None)  # import iceoryx2 -> ImportError
    monkeypatch.setitem(sys.modules, "zmq", None)
    code = bl.main(
        ["--sections", "pairs", "--transports", "blocks,iceoryx2,zmq", "--payloads", "64B",
         "--schedules", "back-to-back", "-n", "40", "--waits", "yield"]
    )  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0
    assert "skipped iceoryx2: not installed" in out and "skipped zmq: not installed" in out
    assert "blocks" in out and "64B" in out


def test_copy_cost_compares_against_two_copies():
    c = bl.copy_cost(reps=5, run_id="benchtestcopy")
    assert c["bytes"] == bl.payload_specs()["fisheye_frame"].payload_bytes
    assert c["write_read_us"] > 0 and c["two_copyto_us"] > 0
    assert list_segments("benchtestcopy") == []


def test_unknown_transport_is_a_usage_error(capsys):
    assert bl.main(["--transports", "carrier_pigeon"]) == 2
    assert "carrier_pigeon" in capsys.readouterr().err
