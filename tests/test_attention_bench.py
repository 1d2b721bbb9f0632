"""The attention-model cost bench: its figures for a preset, parts included, in its JSON."""

from __future__ import annotations

import json

from avsn.perception.attention.bench import main


def test_bench_reports_latency_and_its_parts(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["--presets", "tiny", "--runs", "3", "--json", str(out)]) == 0
    row = json.loads(out.read_text())["presets"][0]
    assert row["preset"] == "tiny" and row["tokens"] == row["bottleneck_px"] ** 2 * 5
    assert row["latency_ms_median"] > 0 and row["encoders_ms"] > 0 and row["attention_block_ms"] > 0
    # the parts are pieces of one prediction (generous: they are timed apart, on a shared machine)
    assert row["encoders_ms"] + row["attention_block_ms"] < 3 * row["latency_ms_median"]
    assert "| tiny | 10x10 |" in capsys.readouterr().out
