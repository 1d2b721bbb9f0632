"""The sim role under the real supervisor: blocks flow, r1_action drives the rover, staleness stops it.

The run has an ``rl`` role that the supervisor does not start (``--except rl``): the test itself
is the r1_action writer, as a hand-attached driver would be. Its ``kind`` is irrelevant because it
is never started; it only makes the supervisor create r1_action with ``rl`` as its writer.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from runtime_helpers import Run, unique_run_id

from avsn.runtime.shm import list_segments

CONFIG = """
clock: realtime
roles:
  - name: sim
    kind: sim
    rate_hz: 10
    heartbeat_s: 0.5
    startup_timeout_s: 60
    params: {world: island, seed: 3}
  - {name: rl, kind: relay, params: {input: lidar_scan, output: r1_action}}
"""


def drive(block, frame_id, linear_mps, angular_radps=0.0):
    block.write(
        {
            "action_index": np.int32(-1),
            "linear_mps": np.float32(linear_mps),
            "angular_radps": np.float32(angular_radps),
            "vis_window": np.int32(2),
            "pan": np.int8(0),
            "stop_reason": np.int32(0),
            "answered_frame_id": np.int64(frame_id),
        },
        frame_id=frame_id,
    )


@pytest.fixture
def sim_run(tmp_path, monkeypatch):
    monkeypatch.setenv("AVSN_RUN_DIR", str(tmp_path / "runs"))
    config = tmp_path / "run_sim.yaml"
    config.write_text(CONFIG)
    run = Run(tmp_path, config, unique_run_id("simrole"), "--except", "rl", "--duration", "60")
    yield run
    run.cleanup()


def test_sim_role_publishes_and_obeys_r1_action_until_stale(sim_run):
    run = sim_run
    run.wait_manifest(timeout=30)
    state = run.block("robot_state")
    run.wait_for(lambda: state.publish_count > 3, timeout=60, what="robot_state frames")

    # the four blocks of one step carry the same frame id, and the sensors hold real data
    cam = run.block("camera_raw").read()
    truth = run.block("world_truth").read()
    lidar = run.block("lidar_scan").read()
    assert cam is not None and truth is not None and lidar is not None
    assert cam.data["rgb"].shape == (640, 640, 3) and cam.data["rgb"].std() > 5
    depth = cam.data["depth_m"]
    assert np.isfinite(depth[320, 320]) and depth[320, 320] > 0
    assert int(truth.data["ped_count"]) == 3  # island has three pedestrians
    assert lidar.data["ranges_m"].shape == (306,) and np.all(lidar.data["ranges_m"] > 0)

    # with no r1_action written yet the rover stands
    assert abs(float(state.read().data["velocities"][0])) < 1e-3

    action = run.block("r1_action")
    peak = 0.0
    t_end = time.monotonic() + 2.0
    while time.monotonic() < t_end:
        drive(action, state.read().frame_id, 0.35)
        peak = max(peak, float(state.read().data["velocities"][0]))
        time.sleep(0.05)
    assert peak > 0.2, f"the rover never picked up the commanded 0.35 m/s (peak {peak:.3f})"

    # stop writing: once r1_action is older than its max_age_ms the sim commands zero velocity.
    # The sim steps slower than 10 Hz on a loaded machine, so a fixed 1.5 s sleep can leave it too
    # few steps to decelerate: poll for the stop instead, with a generous deadline.
    last_written = action.publish_count
    run.wait_for(
        lambda: abs(float(state.read().data["velocities"][0])) < 0.02,
        timeout=30,
        what="the rover to stop once r1_action went stale",
    )
    assert action.publish_count == last_written, "nothing wrote r1_action meanwhile"

    segments = list_segments(run.run_id)
    assert segments, "the run's segments should exist while it runs"
    run.cleanup()
    assert list_segments(run.run_id) == []


def test_sim_role_lockstep_advances_only_when_answered(tmp_path, monkeypatch):
    monkeypatch.setenv("AVSN_RUN_DIR", str(tmp_path / "runs"))
    config = tmp_path / "run_sim_lockstep.yaml"
    config.write_text(CONFIG.replace("clock: realtime", "clock: lockstep"))
    run = Run(tmp_path, config, unique_run_id("simlock"), "--except", "rl", "--duration", "60")
    try:
        run.wait_manifest(timeout=30)
        state, action = run.block("robot_state"), run.block("r1_action")
        run.wait_for(lambda: state.publish_count >= 1, timeout=60, what="frame 0")
        time.sleep(0.5)
        assert state.publish_count == 1, "lockstep: no frame beyond 0 before it is answered"
        poses = []
        for k in range(5):
            snap = run.wait_for(lambda k=k: (s := state.read()) and s.frame_id == k and s, what=f"frame {k}")
            poses.append(snap.data["pose"][:2].copy())
            drive(action, k, 0.7)
        run.wait_for(lambda: state.read().frame_id == 5, what="frame 5")
        time.sleep(0.3)
        assert state.read().frame_id == 5, "frame 6 came without an answer to frame 5"
        # 0.7 m/s within the acceleration limit: the rover moved between answered frames
        assert np.linalg.norm(poses[-1] - poses[0]) > 0.02
    finally:
        run.cleanup()
