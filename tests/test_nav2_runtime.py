"""The Nav2-like baseline drives the rover in the multi-process runtime (the rl role, realtime)."""

from __future__ import annotations

import pytest
from runtime_helpers import Run, unique_run_id

from avsn.runtime.run_config import default_run_config_path


@pytest.mark.slow
def test_rl_role_drives_with_nav2(tmp_path, monkeypatch):
    text = (
        default_run_config_path()
        .read_text()
        .replace("params: {policy: goal_seek_scan}", "params: {policy: nav2}")
    )
    assert "policy: nav2}" in text
    config = tmp_path / "run_nav2.yaml"
    config.write_text(text)
    monkeypatch.setenv("AVSN_RUN_DIR", str(tmp_path / "runs"))
    monkeypatch.setenv("AVSN_CACHE_DIR", str(tmp_path / "cache"))
    run = Run(tmp_path, config, unique_run_id("nav2"), "--duration", "90")
    try:
        run.wait_manifest(timeout=30)
        state, action = run.block("robot_state"), run.block("r1_action")

        def driving():
            a, s = action.read(), state.read()
            return (
                a
                and int(a.data["action_index"]) == -1  # outside the 180-way space
                and float(a.data["linear_mps"]) > 0.1
                and s
                and float(s.data["velocities"][0]) > 0.1
            )

        run.wait_for(driving, timeout=80, what="the rover driven forward by nav2")
    finally:
        run.cleanup()
