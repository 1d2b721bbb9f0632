"""Replaying a lockstep recording in lockstep reproduces the recorded ``r1_observation`` byte for
byte, and with the same (seeded) policy the same ``r1_action``: the sim role is replaced by the
replay role, frame_acquisition, fusion and rl run live. About 15 s."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
from runtime_helpers import LOCKSTEP_PIPELINE, record_lockstep_run

from avsn.agent.role import read_recording
from avsn.record.mcap_file import Recording

FRAMES = 12
CONFIG = (
    LOCKSTEP_PIPELINE
    + """\
  - name: recorder
    kind: avsn.record.recorder:RecorderRole
    rate_hz: 200
    params: {{path: "{mcap}"}}
"""
)
REPLAY = "import sys; from avsn.record.cli import replay_main; sys.exit(replay_main())"


def _by_frame(path, block):
    return {s.frame_id: s for s in Recording(path).snapshots([block])}


def test_lockstep_replay_is_byte_identical(tmp_path, monkeypatch):
    monkeypatch.setenv("AVSN_RUN_DIR", str(tmp_path / "runs"))
    rl_a, rl_b = tmp_path / "rl_a.msgpack", tmp_path / "rl_b.msgpack"
    mcap_a, mcap_b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    text = CONFIG.format(frames=FRAMES, cache=tmp_path / "lut", record=rl_a, mcap=mcap_a)
    # The recorder never holds a writer back, so on two busy cores it can miss a frame (it counts
    # it as dropped). A replay needs every frame: record again, at most twice, until none is missed.
    for attempt in range(3):
        original = record_lockstep_run(tmp_path, text, rl_a, FRAMES, f"rra{attempt}")
        summary = Recording(mcap_a).scan().metadata["avsn.recording"]
        if not any(summary["dropped"].values()) and summary["queue_dropped"] == 0:
            break
        rl_a.unlink()
    assert not any(summary["dropped"].values()) and summary["queue_dropped"] == 0, summary
    sim_frames = sorted(_by_frame(mcap_a, "camera_raw"))
    assert sim_frames[:FRAMES] == list(range(FRAMES))

    # the replay: its rl records to rl_b (--set), its own recorder to b.mcap
    proc = subprocess.run(
        [sys.executable, "-c", REPLAY, str(mcap_a), "--clock", "lockstep", "--no-live",
         "--set", f"roles.rl.params.record={rl_b}", "--record", str(mcap_b)],
        capture_output=True, text=True, timeout=180,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "replay finished" in proc.stdout
    replayed = read_recording(rl_b)
    assert [r["frame_id"] for r in replayed] == [r["frame_id"] for r in original]
    for a, b in zip(original, replayed, strict=True):
        for key, value in a["observation"].items():
            assert b["observation"][key].dtype == value.dtype
            assert b["observation"][key].tobytes() == value.tobytes(), (a["frame_id"], key)
        assert b["command"] == a["command"], a["frame_id"]
    # and the replay's own recording holds the same r1_observation / r1_action bytes
    obs_a, obs_b = _by_frame(mcap_a, "r1_observation"), _by_frame(mcap_b, "r1_observation")
    act_a, act_b = _by_frame(mcap_a, "r1_action"), _by_frame(mcap_b, "r1_action")
    # (a lockstep replay without rendering runs faster than a recorder on a loaded machine may copy:
    # what it missed is counted as dropped; what it has must be identical)
    common = sorted(set(obs_a) & set(obs_b))
    assert common
    for k in common:
        for f, v in obs_a[k].fields.items():
            assert np.array_equal(obs_b[k].fields[f], v) and obs_b[k].fields[f].tobytes() == v.tobytes()
    for k in sorted(set(act_a) & set(act_b) & set(range(FRAMES))):
        for f, v in act_a[k].fields.items():
            assert act_b[k].fields[f].tobytes() == v.tobytes(), (k, f)
