"""Lockstep: the multi-process pipeline (sim -> frame_acquisition -> fusion -> rl) and the
in-process environment with camera="fisheye" give byte-identical observations for the same seed
and actions. Both drive with the same seeded random policy; rl records what it saw. About 5 s."""

from __future__ import annotations

import numpy as np
from runtime_helpers import LOCKSTEP_PIPELINE, record_lockstep_run

from avsn.agent.policy import load_policy
from avsn.command import OBSERVATION_KEYS, policy_inputs
from avsn.envs.env import AVSNEnv

FRAMES = 12
CONFIG = LOCKSTEP_PIPELINE


def test_pipeline_and_environment_agree_byte_for_byte(tmp_path, monkeypatch):
    monkeypatch.setenv("AVSN_RUN_DIR", str(tmp_path / "runs"))
    record = tmp_path / "rl.msgpack"
    recs = record_lockstep_run(
        tmp_path,
        CONFIG.format(frames=FRAMES, cache=tmp_path / "lut", record=record),
        record,
        FRAMES,
        "lock",
        timeout=90,
    )

    env = AVSNEnv("island", camera="fisheye", lut_cache_dir=str(tmp_path / "lut"))
    policy = load_policy("random", seed=3)
    policy.reset()
    try:
        obs, info = env.reset(seed=1)
        windows, people = set(), 0
        for k, rec in enumerate(recs):
            got = rec["observation"]
            for key in OBSERVATION_KEYS:
                assert np.array_equal(np.asarray(got[key]).astype(obs[key].dtype), obs[key]), (
                    f"frame {k}: {key} differs between the pipeline and the environment"
                )
            windows.add(int(obs["vis_window"]))
            people += len(env.last_percept.detections)
            cmd = policy.act(policy_inputs(obs, info))
            assert rec["command"]["action_index"] == cmd.action_index
            obs, _, _, _, info = env.step_command(cmd)
        assert len(windows) > 1, "the random policy should have panned at least once"
        assert people > 0, "pedestrians should have been detected (boxes in the fused images)"
    finally:
        env.close()
