"""Pedestrians stay on their patrol routes and out of obstacles; the react switch works."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from sim_worlds import flat_world

from avsn.sim import geometry2d as g2
from avsn.sim.layout import WORLD_NAMES, generate_layout, load_world
from avsn.sim.pedestrians import Pedestrians
from avsn.sim.simulator import Simulator


def _distance_to_route(points: np.ndarray, route: np.ndarray) -> np.ndarray:
    closed = np.vstack([route, route[:1]])
    best = np.full(len(points), np.inf)
    for a, b in itertools.pairwise(closed):
        ab = b - a
        t = np.clip(((points - a) @ ab) / (ab @ ab), 0, 1)
        best = np.minimum(best, np.linalg.norm(points - (a + t[:, None] * ab), axis=1))
    return best


def _patrol(world: str, seconds: float, seed: int = 0):
    cfg = load_world(world)
    layout = generate_layout(cfg, seed)
    peds = Pedestrians(cfg.pedestrians, layout.routes, layout.circles, layout.rects)
    peds.reset(np.random.default_rng(seed))
    dt = 1 / 30
    worst_route = np.zeros(peds.count)
    worst_obstacle = np.inf
    waypoints_hit = np.zeros(peds.count, int)
    last_target = peds.target.copy()
    speeds = []
    for _ in range(int(seconds / dt)):
        peds.step(dt)
        for i, route in enumerate(layout.routes):
            worst_route[i] = max(worst_route[i], _distance_to_route(peds.pos[i : i + 1], route)[0])
        d, _ = g2.point_distances(peds.pos, layout.circles, layout.rects)
        worst_obstacle = min(worst_obstacle, (d - cfg.pedestrians.radius_m).min())
        waypoints_hit += peds.target != last_target
        last_target = peds.target.copy()
        speeds.append(np.linalg.norm(peds.vel, axis=1))
    return cfg, peds, worst_route, worst_obstacle, waypoints_hit, np.array(speeds)


def _check(world, seconds):
    cfg, _peds, worst_route, worst_obstacle, hits, speeds = _patrol(world, seconds)
    assert worst_route.max() < 1.5, f"{world}: strayed {worst_route.max():.2f} m from a route"
    assert worst_obstacle > -1e-6, f"{world}: a pedestrian entered an obstacle by {-worst_obstacle:.3f} m"
    assert (hits >= max(1, int(seconds / 20))).all(), f"{world}: waypoints reached {hits}"
    cruise = np.median(speeds[len(speeds) // 4 :], axis=0)
    lo, hi = cfg.pedestrians.speed_mps
    assert ((cruise > 0.8 * lo) & (cruise < 1.05 * hi)).all(), cruise


@pytest.mark.parametrize("world", WORLD_NAMES)
def test_patrols_short(world):
    _check(world, 60.0)


@pytest.mark.slow
@pytest.mark.parametrize("world", WORLD_NAMES)
def test_patrols_long(world):
    _check(world, 900.0)


def test_speeds_vary_per_person_and_seed():
    cfg = load_world("inspection")
    layout = generate_layout(cfg, 0)
    peds = Pedestrians(cfg.pedestrians, layout.routes, layout.circles, layout.rects)
    peds.reset(np.random.default_rng(0))
    a = peds.speed.copy()
    peds.reset(np.random.default_rng(1))
    assert len(set(a)) == 3 and not np.array_equal(a, peds.speed)
    assert ((a >= 1.0) & (a <= 1.3)).all()


@pytest.mark.parametrize("react", [False, True])
def test_react_to_robot_switch(react):
    """A robot parked on a patrol leg: scripted actors walk into it, reacting ones keep away."""
    with Simulator(flat_world(pedestrians=1, react=react), windows=()) as sim:
        sim.reset(0)
        route = sim.layout.routes[0]
        mid = (route[0] + route[1]) / 2
        sim.place_robot(mid[0], mid[1], 0.0)
        start = route[0] + 0.2 * (route[1] - route[0])
        sim.place_pedestrians(start[None])
        sim.peds.target[0] = 1
        closest = min(sim.step(0.0, 0.0).truth.ped_dist_m[0] for _ in range(80))
    if react:
        assert closest > 0.2
    else:
        assert closest < 0.05
