"""World YAML validation, seeded determinism and the curriculum knobs."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
import yaml

from avsn.config import ConfigError, from_dict, load_yaml
from avsn.errors import TooManyPedestrians
from avsn.limits import FUSED_SIZE_PX, HEAT_VECTOR_DIM, LIDAR_BEAMS, MAX_PEDESTRIANS
from avsn.runtime.layout import load_layout
from avsn.sim.config import CurriculumConfig, EpisodeConfig, SimConfig, WorldConfig
from avsn.sim.layout import WORLD_NAMES, generate_layout, load_world, world_path
from avsn.sim.simulator import NoFreePose, Simulator


def _yaml(tmp_path, data):
    path = tmp_path / "w.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _base():
    return yaml.safe_load(world_path("inspection").read_text())


def test_builtin_worlds_load():
    counts = {w: load_world(w).pedestrians.count for w in WORLD_NAMES}
    assert counts == {"inspection": 3, "construction": 2, "island": 3}
    assert load_world("island").pedestrians.route_style == "cross"


def test_unknown_key_is_named(tmp_path):
    data = _base()
    data["terrain"]["slop_deg"] = [1, 1]
    with pytest.raises(ConfigError, match=r"terrain\.slop_deg.*unknown key"):
        load_yaml(WorldConfig, _yaml(tmp_path, data))


def test_negative_density_is_refused(tmp_path):
    data = _base()
    data["curriculum"] = {"density_scale": -0.5}
    with pytest.raises(ConfigError, match="density_scale must be >= 0"):
        load_yaml(WorldConfig, _yaml(tmp_path, data))
    data = _base()
    data["obstacles"][0]["count"] = -1
    with pytest.raises(ConfigError, match=r"obstacles\[0\].*count must be >= 0"):
        load_yaml(WorldConfig, _yaml(tmp_path, data))


def test_more_pedestrians_than_routes_is_refused(tmp_path):
    data = _base()
    data["pedestrians"]["routes"] = 2
    with pytest.raises(ConfigError, match=r"count \(3\) exceeds the number of patrol routes \(2\)"):
        load_yaml(WorldConfig, _yaml(tmp_path, data))
    with pytest.raises(ConfigError, match="exceeds the world's pedestrian count"):
        from_dict(WorldConfig, {**_base(), "curriculum": {"pedestrians": 4}})


@pytest.mark.parametrize("name", WORLD_NAMES)
def test_same_seed_same_world(name):
    cfg = load_world(name)
    a, b, c = generate_layout(cfg, 7), generate_layout(cfg, 7), generate_layout(cfg, 8)
    assert a.obstacles == b.obstacles
    assert np.array_equal(a.terrain.heights_m, b.terrain.heights_m)
    assert all(np.array_equal(x, y) for x, y in zip(a.routes, b.routes, strict=True))
    assert a.obstacles != c.obstacles


def test_same_seed_same_episode_bit_for_bit():
    def run(seed):
        with Simulator("island", windows=(2,)) as sim:
            r = sim.reset(seed)
            frames = [r.frame.windows[2].rgb]
            for k in range(15):
                r = sim.step(0.35, 0.5 * np.sin(k), panned=k % 3 == 0)
            frames.append(r.frame.windows[2].rgb)
            return r, frames

    (r1, f1), (r2, f2), (r3, _) = run(3), run(3), run(4)
    assert np.array_equal(r1.truth.robot_pose, r2.truth.robot_pose)
    assert np.array_equal(r1.truth.ped_xy, r2.truth.ped_xy)
    assert np.array_equal(r1.frame.lidar_m, r2.frame.lidar_m)
    assert all(np.array_equal(a, b) for a, b in zip(f1, f2, strict=True))
    assert r1.reward == r2.reward
    assert not np.array_equal(r1.truth.robot_pose, r3.truth.robot_pose)


def test_curriculum_knobs():
    cfg = load_world("construction")
    full = generate_layout(cfg, 1)
    half = generate_layout(dataclasses.replace(cfg, curriculum=CurriculumConfig(density_scale=0.5)), 1)
    none = generate_layout(dataclasses.replace(cfg, curriculum=CurriculumConfig(density_scale=0.0)), 1)
    assert len(none.obstacles) == 0 < len(half.obstacles) < len(full.obstacles)
    one = dataclasses.replace(load_world("inspection"), curriculum=CurriculumConfig(pedestrians=1))
    with Simulator(one, windows=()) as sim:
        assert len(sim.reset(0).truth.ped_xy) == 1
    zero = dataclasses.replace(load_world("inspection"), curriculum=CurriculumConfig(pedestrians=0))
    with Simulator(zero, windows=()) as sim:
        r = sim.step(0.2, 0.0) if sim.reset(0) else None
        assert len(r.truth.ped_xy) == 0 and r.reward.proxemic == 0


def test_worlds_match_their_descriptions():
    insp, cons, isl = (generate_layout(load_world(w), 0) for w in WORLD_NAMES)
    assert {o.kind for o in insp.obstacles} == {"tank", "pipe", "container", "rack"}
    assert {o.kind for o in isl.obstacles} == {"rock"}
    assert len(cons.obstacles) > 2 * len(insp.obstacles)  # dense clutter
    assert cons.free_grid.mean() < insp.free_grid.mean()
    slope = np.gradient(insp.terrain.heights_m, insp.terrain.res_m)
    assert np.mean(np.hypot(*slope)) > 0.05  # sloped
    # island patrols cross the goal-area center: every route passes within 3 m of it
    for route in isl.routes:
        closed = np.vstack([route, route[:1]])
        pts = np.concatenate([np.linspace(a, b, 50) for a, b in itertools.pairwise(closed)])
        assert np.linalg.norm(pts, axis=1).min() < 3.0


def test_a_world_with_more_pedestrians_than_the_blocks_hold_is_refused_at_load(tmp_path):
    data = _base()
    data["pedestrians"].update(count=MAX_PEDESTRIANS + 1, routes=MAX_PEDESTRIANS + 1)
    path = _yaml(tmp_path, data)
    with pytest.raises(TooManyPedestrians) as err:
        load_world(str(path))
    msg = str(err.value)
    assert (
        str(path) in msg
        and f"{MAX_PEDESTRIANS + 1} pedestrians" in msg
        and f"at most {MAX_PEDESTRIANS}" in msg
    )
    assert isinstance(err.value, ConfigError)  # commands that validate configs up front exit 2 on it
    # a world built in code is checked when the simulator gets it, before pybullet starts
    cfg = from_dict(WorldConfig, data)
    with pytest.raises(TooManyPedestrians, match="<WorldConfig>"):
        Simulator(cfg)


def test_the_layouts_fields_are_sized_by_the_one_set_of_limits():
    blocks = load_layout().blocks
    truth = blocks["world_truth"].fields
    assert truth["ped_xy"].shape == (MAX_PEDESTRIANS, 2)
    assert truth["ped_vel"].shape == (MAX_PEDESTRIANS, 2)
    assert truth["closest_dist_m"].shape == (MAX_PEDESTRIANS,)
    obs = blocks["r1_observation"].fields
    assert obs["fused_image"].shape == (FUSED_SIZE_PX, FUSED_SIZE_PX, 3)
    assert obs["heat_vector"].shape == (HEAT_VECTOR_DIM,)
    assert blocks["attention_heatmap"].fields["density"].shape == (HEAT_VECTOR_DIM,)
    assert blocks["lidar_scan"].fields["ranges_m"].shape == (LIDAR_BEAMS,)


def test_a_goal_that_cannot_be_placed_is_a_named_error_not_a_silent_pose():
    cfg = SimConfig(episode=EpisodeConfig(goal_min_distance_m=500.0))  # farther than any world reaches
    with Simulator("construction", cfg, world_seed=3, windows=()) as sim, pytest.raises(NoFreePose) as err:
        sim.reset(7)
    msg = str(err.value)
    assert "'construction'" in msg and "layout seed 3" in msg and "reset seed 7" in msg and "goal" in msg


def test_a_start_pose_that_cannot_be_found_is_a_named_error():
    with Simulator("inspection", world_seed=1, windows=()) as sim:
        sim.reset(0)
        sim.rover.collides = lambda *a, **k: True  # every candidate pose collides
        with pytest.raises(NoFreePose, match=r"rover's start.*500 tries"):
            sim.reset(5)
