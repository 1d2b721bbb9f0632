"""The attention_inference role in the running system: in lockstep, the pipeline
(sim -> frame_acquisition -> attention_inference + fusion -> rl) and the environment with
heat="attention", camera="fisheye", heat_period_s=0 give byte-identical observations, heat vector
included; the heat vector is zero until the 2 s history is full (frame 20) and not after.
A small untrained network stands in for the shipped weights (same code path, fast)."""

from __future__ import annotations

import numpy as np
from attention_model_data import write_tiny_weights
from runtime_helpers import record_lockstep_run

from avsn.agent.policy import load_policy
from avsn.command import OBSERVATION_KEYS, policy_inputs
from avsn.envs.env import AVSNEnv

FRAMES = 26
CONFIG = """
clock: lockstep
lockstep_tick_limit: {frames}
roles:
  - {{name: sim, kind: sim, heartbeat_s: 0.5, startup_timeout_s: 60, params: {{world: island, seed: 2}}}}
  - {{name: frame_acquisition, kind: frame_acquisition, heartbeat_s: 0.5, params: {{source: sim}}}}
  - name: attention_inference
    kind: attention_inference
    heartbeat_s: 0.5
    startup_timeout_s: 60
    params: {{detector: sim, weights: "{weights}", lut_cache_dir: "{cache}"}}
  - name: fusion
    kind: fusion
    heartbeat_s: 0.5
    startup_timeout_s: 60
    params: {{detector: sim, depth: sim, lut_cache_dir: "{cache}"}}
  - name: rl
    kind: rl
    heartbeat_s: 0.5
    startup_timeout_s: 60
    params: {{policy: random, policy_params: {{seed: 5}}, record: "{record}"}}
"""


def test_lockstep_pipeline_with_attention_equals_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("AVSN_RUN_DIR", str(tmp_path / "runs"))
    w = write_tiny_weights(tmp_path / "tiny.pt")
    record = tmp_path / "rl.msgpack"
    recs = record_lockstep_run(
        tmp_path,
        CONFIG.format(frames=FRAMES, cache=tmp_path / "lut", record=record, weights=w),
        record,
        FRAMES,
        "lockheat",
        timeout=150,
    )

    env = AVSNEnv(
        "island", camera="fisheye", heat="attention", heat_weights=str(w), heat_period_s=0.0,
        detector="sim", lut_cache_dir=str(tmp_path / "lut"),
    )  # fmt: skip
    policy = load_policy("random", seed=5)
    policy.reset()
    try:
        obs, info = env.reset(seed=2)
        for k, rec in enumerate(recs):
            got = rec["observation"]
            for key in OBSERVATION_KEYS:
                assert np.array_equal(np.asarray(got[key]).astype(obs[key].dtype), obs[key]), (
                    f"frame {k}: {key} differs between the pipeline and the environment"
                )
            # the history covers -2.0 s from frame 20 on (10 Hz): no heat before, heat after
            assert (np.abs(obs["heat_vector"]).sum() > 0) == (k >= 20), f"frame {k}"
            obs, _, _, _, info = env.step_command(policy.act(policy_inputs(obs, info)))
    finally:
        env.close()
