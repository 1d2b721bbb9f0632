"""The perception roles under the real supervisor: a video file drives fusion end to end."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from runtime_helpers import Run, unique_run_id

from avsn.perception.fusion import load_stats, quantize
from avsn.perception.lut_bank import LutBank
from avsn.perception.pipeline import Perception, rectified_view
from avsn.perception.roles import FRESH_FRAME
from avsn.perception.sources import CameraSource, SourceError, VideoSource, to_fisheye_frame

CONFIG = """
clock: realtime
roles:
  - name: frame_acquisition
    kind: frame_acquisition
    rate_hz: 20
    params: {{source: video, path: "{video}", loop: false}}
  - name: fusion
    kind: fusion
    startup_timeout_s: 60
    params: {{detector: hog, lut_cache_dir: "{cache}"}}  # hog: no model to load before the short video ends
"""


def write_video(path, frames=30):
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 20, (800, 640))  # not square
    assert out.isOpened()
    yy, xx = np.mgrid[0:640, 0:800]
    for k in range(frames):
        img = np.zeros((640, 800, 3), np.uint8)
        img[..., 1] = ((xx + yy) // 4 % 256).astype(np.uint8)
        x0 = 200 + 10 * k  # a bright square moving right through the center windows
        img[280:360, x0 : x0 + 80] = 255
        out.write(img)
    out.release()


def test_center_crop_and_resize_to_the_fisheye_size():
    img = np.zeros((480, 640, 3), np.uint8)
    img[:, :80] = (255, 0, 0)  # BGR blue: cropped away
    img[:, 80:560] = (0, 0, 255)  # BGR red
    rgb = to_fisheye_frame(img)
    assert rgb.shape == (640, 640, 3)
    assert np.all(rgb[320, 5:-5] == (255, 0, 0))


def test_sources_that_cannot_open_say_what(tmp_path):
    with pytest.raises(SourceError, match="no file"):
        VideoSource(tmp_path / "missing.avi")
    (tmp_path / "junk.avi").write_bytes(b"not a video")
    with pytest.raises(SourceError, match="cannot open"):
        VideoSource(tmp_path / "junk.avi")
    with pytest.raises(SourceError, match="camera 97"):
        CameraSource(97)


@pytest.fixture
def video(tmp_path):
    path = tmp_path / "fisheye.avi"
    write_video(path)
    return path


def test_video_file_drives_fusion_end_to_end(tmp_path, monkeypatch, video):
    monkeypatch.setenv("AVSN_RUN_DIR", str(tmp_path / "runs"))
    config = tmp_path / "run_video.yaml"
    config.write_text(CONFIG.format(video=video, cache=tmp_path / "lut"))
    run = Run(tmp_path, config, unique_run_id("video"), "--duration", "60")
    seen = {}
    try:
        run.wait_manifest(timeout=30)
        obs = run.block("r1_observation")
        frames = run.block("fisheye_frame")

        def collect():
            s = obs.read()
            if s and s.valid:
                seen[s.frame_id] = s
            return len(seen) >= 5

        run.wait_for(collect, timeout=60, what="five observations from the video")
        f = frames.read()
        assert int(f.data["source_kind"]) == 1 and not bool(f.data["has_depth"])
        # the video ends (loop: false): the source says so and fusion publishes "invalid"
        run.wait_for(lambda: not frames.latest_meta()[3], timeout=30, what="the end of the video")
        run.wait_for(lambda: not obs.latest_meta()[3], timeout=5, what="an invalid observation")
    finally:
        run.cleanup()

    # each observation is what the in-process perception makes of the same video frame
    bank = LutBank(cache_dir=tmp_path / "lut")
    perception = Perception("hog", "none")
    src = VideoSource(video, loop=False)
    decoded = [src.read() for _ in range(30)]
    src.close()
    for frame_id, snap in seen.items():
        d = snap.data
        assert int(d["inputs_fresh"]) == FRESH_FRAME  # no robot_state, r1_action or heatmap in this run
        assert int(d["vis_window"]) == 2
        view = rectified_view(bank, decoded[frame_id], None, None, 2)
        expected = perception.perceive(view, 2).fused_image
        assert np.array_equal(d["fused_image"], expected), f"frame {frame_id}"
    images = [s.data["fused_image"] for s in seen.values()]
    assert any(not np.array_equal(images[0], im) for im in images[1:]), "the square moves"
    assert all(np.ptp(im[..., 2]) == 0 for im in images), "no depth: a constant depth channel"


HEAT_CONFIG = """
clock: realtime
roles:
  - name: frame_acquisition
    kind: frame_acquisition
    rate_hz: 20
    params: {{source: video, path: "{video}", loop: true}}
  - {{name: attention_inference, kind: relay, params: {{input: fisheye_frame, output: attention_heatmap}}}}
  - name: fusion
    kind: fusion
    startup_timeout_s: 60
    params: {{lut_cache_dir: "{cache}"}}
"""


def test_fusion_uses_the_heatmap_only_while_it_is_fresh(tmp_path, monkeypatch, video):
    # attention_inference is never started (--except): the test writes its block by hand
    monkeypatch.setenv("AVSN_RUN_DIR", str(tmp_path / "runs"))
    config = tmp_path / "run_heat.yaml"
    config.write_text(HEAT_CONFIG.format(video=video, cache=tmp_path / "lut"))
    run = Run(tmp_path, config, unique_run_id("heat"), "--except", "attention_inference", "--duration", "60")
    try:
        run.wait_manifest(timeout=30)
        obs, heat = run.block("r1_observation"), run.block("attention_heatmap")
        heatmap = np.zeros((96, 96), np.float32)
        heatmap[30:40, 60:62] = 0.5  # rows 30..39, columns 60..61

        def write_heat():
            heat.write({"heatmap": heatmap, "density": np.zeros(192, np.float32)})

        def fresh_observation():
            write_heat()  # keep it fresh until fusion (which loads its detector first) has used it
            s = obs.read()
            return s and int(s.data["inputs_fresh"]) & 4 and s

        fresh = run.wait_for(
            fresh_observation,
            timeout=30,
            what="an observation with a fresh heatmap",
        )
        v = fresh.data["heat_vector"]
        assert v[60] == pytest.approx(5.0) and v[61] == pytest.approx(5.0) and v[59] == 0.0  # 10 rows x 0.5
        assert v[96 + 30] == pytest.approx(1.0) and v[96 + 40] == 0.0  # 2 columns x 0.5
        # the center window is selected: the heatmap also shows in channel 1 (edges) by maximum
        stats = load_stats()
        floor = quantize(np.float32((0.5 - stats.mean[1]) / stats.std[1]))
        assert np.all(fresh.data["fused_image"][30:40, 60:62, 1] >= floor)
        # stop writing: after attention_heatmap's max_age_ms (1 s) fusion goes back to zeros
        stale = run.wait_for(
            lambda: (s := obs.read()) and not int(s.data["inputs_fresh"]) & 4 and s,
            timeout=10,
            what="an observation without the stale heatmap",
        )
        assert np.all(stale.data["heat_vector"] == 0.0)
    finally:
        run.cleanup()
