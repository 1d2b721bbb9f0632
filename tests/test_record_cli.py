"""``avsn-record info`` (channels, counts, duration, drops) and ``export`` (PNG frames, a video)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from record_helpers import pipeline_snapshot

from avsn.record.cli import record_main
from avsn.record.foxglove_msgs import viewer_messages
from avsn.record.mcap_file import RecordingWriter
from avsn.runtime.layout import load_layout

FRAMES = 6


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "r.mcap"
    layout = load_layout()
    rng = np.random.default_rng(0)
    w = RecordingWriter(path, {"run_id": "cli", "clock": "lockstep"})
    for b in ("camera_raw", "r1_observation"):
        w.add_block(layout.blocks[b])
    for k in range(FRAMES):
        for b in ("camera_raw", "r1_observation"):
            s = pipeline_snapshot(b, k, rng, layout)
            t = 1_000_000_000 + k * 100_000_000  # 10 Hz
            w.write_exact(s, t)
            for topic, msg in viewer_messages(s, t):
                w.write_viewer(topic, msg, t)
    w.finish({"written": {"camera_raw": FRAMES}, "dropped": {"camera_raw": 2}, "queue_dropped": 1})
    return path


def test_info_lists_channels_counts_duration_and_drops(recording, capsys):
    assert record_main(["info", str(recording)]) == 0
    out = capsys.readouterr().out
    assert "run cli  clock lockstep" in out
    assert f"duration {(FRAMES - 1) * 0.1:.2f} s" in out
    lines = {ln.split()[0]: ln.split() for ln in out.splitlines() if ln.startswith("/")}
    assert lines["/avsn/block/camera_raw"][1:4] == ["msgpack", "-", str(FRAMES)]
    assert lines["/camera/fisheye"][1:4] == ["protobuf", "foxglove.CompressedImage", str(FRAMES)]
    assert float(lines["/camera/fisheye"][4]) == pytest.approx(10.0)
    assert "2 unseen snapshots" in out and "1 dropped by a full writer queue" in out


def test_export_block_field_to_png_frames(recording, tmp_path):
    out = tmp_path / "png"
    assert record_main(["export", str(recording), "--channel", "r1_observation", "--out", str(out)]) == 0
    files = sorted(out.glob("*.png"))
    assert len(files) == FRAMES
    img = cv2.imread(str(files[0]))
    assert img.shape == (96, 96, 3)


def test_export_viewer_channel_to_video(recording, tmp_path):
    out = tmp_path / "fisheye.mp4"
    assert record_main(["export", str(recording), "--channel", "/camera/fisheye", "--out", str(out)]) == 0
    cap = cv2.VideoCapture(str(out))
    n = 0
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        assert frame.shape == (640, 640, 3)
        n += 1
    cap.release()
    assert n == FRAMES


def test_replay_refuses_a_recording_it_cannot_replay(recording, capsys):
    from avsn.record.cli import replay_main

    assert replay_main([str(recording)]) == 2
    assert "no run config" in capsys.readouterr().err


def test_bad_input_exits_2(tmp_path, capsys):
    assert record_main(["info", str(tmp_path / "missing.mcap")]) == 2
    assert "no such file" in capsys.readouterr().err
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file at all")
    assert record_main(["info", str(tmp_path / "junk.mcap")]) == 2


def test_supervisor_flags_add_the_roles_and_refuse_bad_values(capsys):
    from avsn.runtime.cli import RECORDER_KIND, WEB_KIND, supervisor_main, with_watch_roles
    from avsn.runtime.run_config import load_run_config

    config = with_watch_roles(load_run_config(None), "x.mcap", "camera_raw, r1_action", "0.0.0.0:9000")
    extra = {r.name: r for r in config.roles[-2:]}
    assert extra["recorder"].kind == RECORDER_KIND
    assert extra["recorder"].params == {"path": "x.mcap", "blocks": ["camera_raw", "r1_action"]}
    assert extra["web"].kind == WEB_KIND and extra["web"].params == {"host": "0.0.0.0", "port": 9000}
    default_host = with_watch_roles(load_run_config(None), None, None, ":8080").roles[-1].params["host"]
    assert default_host == "127.0.0.1"
    assert supervisor_main(["start", "--web", "localhost"]) == 2
    assert "expected HOST:PORT" in capsys.readouterr().err
    assert supervisor_main(["start", "--record-blocks", "camera_raw"]) == 2
    assert "needs --record" in capsys.readouterr().err
