"""Block fields of the sim role (dtypes and shapes of shm_layout.yaml) and the stale -> stop rule."""

from __future__ import annotations

import numpy as np
import pytest
from sim_worlds import flat_world

from avsn.sim.role_io import (
    BlockShapeError,
    camera_raw_fields,
    lidar_scan_fields,
    motion_from_action,
    robot_state_fields,
    world_truth_fields,
)
from avsn.sim.simulator import Simulator

EXPECTED = {
    "camera_raw": {
        "rgb": ("uint8", (640, 640, 3)),
        "depth_m": ("float32", (640, 640)),
        "person_id": ("uint8", (640, 640)),
    },
    "robot_state": {
        "pose": ("float64", (6,)),
        "imu": ("float32", (3,)),
        "velocities": ("float32", (2,)),
        "goal_xy": ("float32", (2,)),
        "target": ("float32", (2,)),
        "sim_time_s": ("float64", ()),
    },
    "lidar_scan": {"ranges_m": ("float32", (306,))},
    "world_truth": {
        "ped_xy": ("float32", (3, 2)),
        "ped_vel": ("float32", (3, 2)),
        "ped_count": ("int32", ()),
        "closest_dist_m": ("float32", (3,)),
        "contact_count": ("int32", ()),
        "goal_xy": ("float32", (2,)),
        "episode": ("int64", ()),
        "goals_reached": ("int64", ()),
        "step": ("int64", ()),
    },
}


@pytest.fixture(scope="module")
def step_result():
    with Simulator(flat_world(pedestrians=2), windows=(), fisheye=True) as sim:
        sim.reset(0)
        yield sim.step(0.3, 0.1)


def test_fields_match_the_contract(step_result):
    made = {
        "camera_raw": camera_raw_fields(step_result),
        "robot_state": robot_state_fields(step_result),
        "lidar_scan": lidar_scan_fields(step_result),
        "world_truth": world_truth_fields(step_result),
    }
    for block, fields in EXPECTED.items():
        assert set(made[block]) == set(fields), block
        for name, (dtype, shape) in fields.items():
            arr = np.asarray(made[block][name])
            assert arr.dtype == np.dtype(dtype) and arr.shape == shape, (
                f"{block}.{name}: {arr.dtype} {arr.shape}"
            )
    wt = made["world_truth"]
    assert wt["ped_count"] == 2 and np.isinf(wt["closest_dist_m"][2]) and (wt["ped_xy"][2] == 0).all()
    assert np.allclose(wt["ped_xy"][:2], step_result.truth.ped_xy)


def test_camera_raw_needs_the_fisheye():
    with (
        Simulator(flat_world(pedestrians=0), windows=(2,)) as sim,
        pytest.raises(BlockShapeError, match="fisheye"),
    ):
        camera_raw_fields(sim.reset(0))


def _action(**kw):
    a = dict(
        action_index=6,  # speed 0, heading 2, pan left
        linear_mps=0.35,
        angular_radps=-0.5,
        vis_window=3,
        pan=1,
        stop_reason=0,
        answered_frame_id=41,
    )
    a.update(kw)
    return a


def test_fresh_action_moves():
    cmd = motion_from_action(_action())
    assert (cmd.linear_mps, cmd.angular_radps, cmd.panned, cmd.vis_window, cmd.stale) == (
        0.35,
        -0.5,
        True,
        3,
        False,
    )
    # the pan penalty follows the pan *chosen* (paper 3.4): at the end window the clamp applies
    # none, yet "left" was chosen; policies outside the 180 actions (index -1) pay for what they apply
    assert motion_from_action(_action(pan=0)).panned
    assert not motion_from_action(_action(action_index=7, pan=0)).panned  # pan hold
    assert motion_from_action(_action(action_index=-1, pan=-1)).panned
    assert not motion_from_action(_action(action_index=-1, pan=0)).panned


@pytest.mark.parametrize(
    "action, frame",
    [
        (None, None),
        (_action(stop_reason=1), None),
        (_action(answered_frame_id=40), 41),
        (_action(linear_mps=np.nan), None),
    ],
)
def test_stale_or_refused_action_stops(action, frame):
    cmd = motion_from_action(action, expected_frame_id=frame)
    assert cmd.linear_mps == 0.0 and cmd.angular_radps == 0.0 and cmd.stale and not cmd.panned


def test_lockstep_frame_match_moves():
    assert not motion_from_action(_action(), expected_frame_id=41).stale


def test_role_core_lockstep_waits_for_the_answer():
    from avsn.sim.config import EpisodeConfig, SimConfig
    from avsn.sim.role_core import NotAnsweredError, SimRoleCore

    core = SimRoleCore(
        flat_world(pedestrians=1), SimConfig(episode=EpisodeConfig(max_steps=3)), clock="lockstep"
    )
    try:
        f0 = core.start()
        assert f0.frame_id == 0 and set(f0.blocks) == {
            "camera_raw",
            "robot_state",
            "lidar_scan",
            "world_truth",
        }
        assert not core.ready(None) and not core.ready(_action(answered_frame_id=5))
        with pytest.raises(NotAnsweredError, match="latest frame is 0"):
            core.advance(_action(answered_frame_id=5))
        f1 = core.advance(_action(answered_frame_id=0, linear_mps=0.7, angular_radps=0.0))
        assert f1.frame_id == 1 and not f1.command.stale and f1.command.linear_mps == 0.7
        assert f1.blocks["robot_state"]["velocities"][0] > 0
        f2 = core.advance(_action(answered_frame_id=1))
        f3 = core.advance(_action(answered_frame_id=2))  # third step: truncated, next episode starts
        assert f2.frame_id == 2 and f3.frame_id == 3
        assert f3.blocks["world_truth"]["step"] == 0 and core.episode_seed == 1
    finally:
        core.close()


def test_role_core_realtime_stops_on_stale_action():
    from avsn.sim.role_core import SimRoleCore

    core = SimRoleCore(flat_world(pedestrians=0), clock="realtime")
    try:
        core.start()
        for _ in range(3):
            moving = core.advance(_action(answered_frame_id=123, linear_mps=0.7, angular_radps=0.0))
        assert not moving.command.stale  # realtime does not match frames
        assert core.sim.rover.state.cmd_linear == pytest.approx(0.45)  # 3 x 0.1 s at 1.5 m/s^2
        for _ in range(4):
            stale = core.advance(None)
        assert stale.command.stale and stale.command.linear_mps == 0.0
        assert core.sim.rover.state.cmd_linear == 0.0  # braked to a stop within the acceleration limit
    finally:
        core.close()


@pytest.mark.parametrize("world_seed, rebuilt", [(7, False), (None, True)])
def test_a_fixed_world_seed_keeps_the_layout_across_episodes(world_seed, rebuilt):
    """The default run fixes it: every pybullet rebuild leaks memory (docs/benchmarks.md)."""
    from avsn.sim.config import EpisodeConfig, SimConfig
    from avsn.sim.role_core import SimRoleCore

    core = SimRoleCore(
        flat_world(pedestrians=0), SimConfig(episode=EpisodeConfig(max_steps=2)), world_seed=world_seed
    )
    try:
        core.start()
        scene = core.sim.scene
        for _ in range(3):  # the second step truncates: episode 1 starts
            core.advance(_action(answered_frame_id=0))
        assert core.episode_seed == 1
        assert (core.sim.scene is not scene) == rebuilt
    finally:
        core.close()
