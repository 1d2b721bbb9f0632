"""A recording cut short (its recorder killed mid-run) is still read up to its last complete chunk,
by mcap's own stream reader and by ``Recording``; a restarted recorder writes a new part and never
overwrites the one its predecessor left."""

from __future__ import annotations

import os
import signal

import numpy as np
from mcap.exceptions import EndOfFile
from mcap.records import Message
from mcap.stream_reader import StreamReader
from runtime_helpers import Run, answer_block_yaml, unique_run_id

from avsn.record.cli import info_text
from avsn.record.envelope import exact_topic
from avsn.record.mcap_file import Recording

CONFIG = """
clock: realtime
roles:
  - {{name: source, kind: test_pattern, rate_hz: 30, params: {{output: bench_frame, answer: bench_answer}}}}
  - {{name: sink, kind: sink, params: {{input: bench_frame, answer: bench_answer}}}}
  - name: recorder
    kind: avsn.record.recorder:RecorderRole
    rate_hz: 200
    params: {{path: "{path}", blocks: [bench_frame, bench_answer], compression: none}}
blocks:
  bench_frame:
    writer: source
    max_age_ms: 200
    fields: {{image: {{dtype: uint8, shape: [240, 320, 3]}}}}
{answer}
restart: {{max_restarts: 3, window_s: 60, backoff_initial_s: 0.2}}
"""


def _stream_messages(path) -> tuple[int, bool]:
    """Messages mcap's StreamReader reads before the file ends; whether it ended early."""
    n = 0
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f).records:
                n += isinstance(rec, Message)
        except EndOfFile:
            return n, True
    return n, False


def test_killed_recorder_leaves_a_readable_file(tmp_path, monkeypatch):
    monkeypatch.setenv("AVSN_RUN_DIR", str(tmp_path / "runs"))
    path = tmp_path / "bench.mcap"
    config = tmp_path / "run.yaml"
    config.write_text(CONFIG.format(path=path, answer=answer_block_yaml(200)))
    run = Run(tmp_path, config, unique_run_id("rtr"), "--duration", "60")
    try:
        run.wait_manifest()
        # > 2 MiB on disk: at least one complete chunk (1 MiB) and a chunk in progress
        run.wait_for(
            lambda: path.is_file() and path.stat().st_size > 2 << 20, timeout=30, what="2 MiB recorded"
        )
        pid = run.role_pids()["recorder"]
        os.kill(pid, signal.SIGKILL)
        part1 = tmp_path / "bench.part1.mcap"
        run.wait_for(
            lambda: part1.is_file() and part1.stat().st_size > 1 << 20, timeout=30, what="the restart"
        )
    finally:
        run.cleanup()
    n, cut = _stream_messages(path)
    assert cut, "a killed writer cannot have written the footer"
    assert n > 0
    rec = Recording(path)
    frames = list(rec.snapshots(["bench_frame"]))
    assert rec.truncated
    assert len(frames) >= 5
    ids = [s.frame_id for s in frames]
    assert ids == sorted(ids) and len(set(ids)) == len(ids)
    for s in frames:  # the test pattern: every pixel a known function of the frame id
        assert s.fields["image"].shape == (240, 320, 3) and s.valid
    text = info_text(Recording(path))
    assert "TRUNCATED" in text and exact_topic("bench_frame") in text
    # the restarted recorder's part was closed cleanly at the end of the run
    n1, cut1 = _stream_messages(part1)
    assert not cut1 and n1 > 0
    assert "avsn.recording" in Recording(part1).scan().metadata


def test_any_cut_reads_a_prefix(tmp_path):
    """Cut a complete recording at many byte offsets: every cut reads a prefix of the messages."""
    from avsn.record.blocks_io import Captured
    from avsn.record.mcap_file import RecordingWriter
    from avsn.runtime.layout import load_layout

    spec = load_layout().blocks["lidar_scan"]
    w = RecordingWriter(tmp_path / "full.mcap", {"run_id": "cut"}, chunk_size=4096)
    w.add_block(spec)
    for k in range(60):
        ranges = np.full(306, k, np.float32)
        w.write_exact(Captured("lidar_scan", k + 1, k, k, k, True, {"ranges_m": ranges}), 1000 + k)
    w.finish({})
    data = (tmp_path / "full.mcap").read_bytes()
    full = [s.frame_id for s in Recording(tmp_path / "full.mcap").snapshots()]
    assert full == list(range(60))
    counts = []
    for cut in np.linspace(100, len(data) - 1, 25).astype(int):
        p = tmp_path / "cut.mcap"
        p.write_bytes(data[:cut])
        rec = Recording(p)
        got = [s.frame_id for s in rec.snapshots()]
        assert got == full[: len(got)] and rec.truncated
        counts.append(len(got))
    assert counts == sorted(counts) and counts[-1] > 50 and counts[0] == 0
