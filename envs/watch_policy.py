"""The driving policy that records the attention dataset: keep pedestrians in the center view.

It is a data-collection policy, so it reads the simulator's ground truth (pedestrian positions
and velocities, the goal) directly. A small state machine, each mode lasting a random time:

- ``acquire``: pick a pedestrian 1.5-12 m away (favoring one in sight, i.e. with a clear ray
  from the camera to its torso or head, and one walking across the line of sight) and turn in
  place until it is within +-5 deg of the optical axis (the window is +-20 deg); if it is hidden
  behind something, turn to one in sight instead, and with nobody in sight either wait there
  (``hold``: patrols come back) or drive on (``goal``);
- ``hold``: keep the heading (no rotation) and stand or creep forward for 3-7 s, so the person
  walks across a still view and the future position really differs from the current one;
  ends early when the center window has shown nobody for 1.5 s;
- ``pursue``: follow the person smoothly (bearing-proportional turning, slow driving) for 3-6 s:
  the person stays near the center while the background moves, as on a turning robot;
- ``goal``: drive to the simulator's PointNav goal for 4-8 s, as a navigating robot would;
  people cross the view when they happen to.

Each episode starts at a vantage point (:func:`place_at_vantage`): the free spot that sees the
most of the patrol routes, so walled worlds (construction) show people too. Safety in every
mode: no forward motion with a pedestrian within 1.3 m ahead; after a blocked step
the rover backs off briefly and looks for someone else. Commands stay within the rover's limits
(0.7 m/s, turning at most 1.2 rad/s so frames 0.1 s apart still overlap).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from avsn.quiet_pybullet import import_pybullet
from avsn.sim.layout import sample_free
from avsn.sim.rover import wrap_angle
from avsn.sim.scene import RAY_MASK_WORLD

p = import_pybullet()  # without its "pybullet build time" banner on stdout

MAX_TURN_RADPS = 1.2
WINDOW_HALF_FOV_RAD = math.radians(20.0)
ACQUIRED_RAD = math.radians(5.0)
SEE_RANGE_M = (1.5, 12.0)
STOP_AHEAD_M = 1.3
SIGHT_HEIGHTS_M = (0.9, 1.5)  # torso and head: a person is in sight when a ray to either is clear

MODE_DURATIONS_S = {"acquire": (4.0, 4.0), "hold": (3.0, 7.0), "pursue": (3.0, 6.0), "goal": (4.0, 8.0)}
NEXT_AFTER_ACQUIRE = {"hold": 0.65, "pursue": 0.35}
NEXT_AFTER_WATCH = {"acquire": 0.75, "goal": 0.25}
NEXT_WHEN_HIDDEN = {"hold": 0.6, "goal": 0.4}
UNSEEN_LIMIT_S = 1.5  # a hold ends once nobody was in view this long (not when waiting for someone)


VANTAGE_CANDIDATES = 80
ROUTE_SAMPLE_M = 1.0


def place_at_vantage(sim, rng: np.random.Generator) -> float:
    """Move the rover (before the first frame) to the free spot, of VANTAGE_CANDIDATES random ones,
    that sees the most of the pedestrians' patrol routes (rays at torso height), facing the
    nearest pedestrian in sight. Returns the share of route points seen from there."""
    pts = []
    for route in sim.peds.routes:
        loop = np.vstack([route, route[:1]])
        for a, b in itertools.pairwise(loop):
            n = max(1, int(np.linalg.norm(b - a) / ROUTE_SAMPLE_M))
            pts.extend(a + (b - a) * (np.arange(n)[:, None] / n))
    if not pts:
        return 0.0
    pts = np.asarray(pts)
    pz = sim.layout.terrain.height_at(pts[:, 0], pts[:, 1]) + SIGHT_HEIGHTS_M[0]
    cam_h = sim.cfg.rover.camera_height_m
    best, best_score = None, -1.0
    for _ in range(VANTAGE_CANDIDATES):
        xy = sample_free(sim.layout, rng)[0]
        yaw = float(rng.uniform(-math.pi, math.pi))
        if sim.rover.collides(xy[0], xy[1], yaw) or np.linalg.norm(sim.peds.pos - xy, axis=1).min() < 2.0:
            continue
        dist = np.linalg.norm(pts - xy, axis=1)
        near = (dist >= SEE_RANGE_M[0]) & (dist <= SEE_RANGE_M[1])
        if not near.any():
            continue
        eye = [float(xy[0]), float(xy[1]), float(sim.layout.terrain.height_at(xy[:1], xy[1:])[0] + cam_h)]
        ends = np.concatenate([pts, pz[:, None]], 1)[near]
        hits = p.rayTestBatch(
            [eye] * len(ends), ends.tolist(), collisionFilterMask=RAY_MASK_WORLD, physicsClientId=sim.client
        )
        clear = [h[0] < 0 or h[0] in sim.scene.pedestrian_ids for h in hits]
        score = float(np.sum(clear)) / len(pts)
        if score > best_score:
            best, best_score = (float(xy[0]), float(xy[1]), yaw), score
    if best is None:
        return 0.0
    sim.place_robot(*best)
    seen = np.flatnonzero(WatchPolicy.in_sight(sim))
    if len(seen):
        d = np.linalg.norm(sim.peds.pos[seen] - best[:2], axis=1)
        dx, dy = sim.peds.pos[seen[np.argmin(d)]] - best[:2]
        yaw = math.atan2(dy, dx)
        if not sim.rover.collides(best[0], best[1], yaw):
            sim.place_robot(best[0], best[1], yaw)
    return best_score


class WatchPolicy:
    """``act(sim, persons_in_view) -> (linear_mps, angular_radps)`` once per 10 Hz control step."""

    def __init__(self, seed: int, control_hz: float = 10.0):
        self.rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xA77]))
        self.dt = 1.0 / control_hz
        self.target = None
        self.creep_mps = 0.0
        self.backoff_s = 0.0
        self.mode_counts = {m: 0 for m in MODE_DURATIONS_S}
        self._enter("acquire")

    def _enter(self, mode: str) -> None:
        self.mode = mode
        self.left_s = float(self.rng.uniform(*MODE_DURATIONS_S[mode]))
        self.unseen_s = 0.0
        self.unseen_limit_s = UNSEEN_LIMIT_S
        self.mode_counts[mode] += 1
        if mode == "hold":
            self.creep_mps = float(self.rng.choice([0.0, 0.0, 0.1, 0.2]))
        elif mode == "pursue":
            self.creep_mps = float(self.rng.choice([0.0, 0.2, 0.35]))

    def _choose(self, table: dict[str, float]) -> str:
        names = list(table)
        return str(self.rng.choice(names, p=np.array([table[n] for n in names])))

    @staticmethod
    def in_sight(sim) -> np.ndarray:
        """bool [N]: nothing but the pedestrian lies between the camera and its torso or head."""
        n = sim.peds.count
        if n == 0:
            return np.zeros(0, bool)
        eye, _ = sim.camera_pose()
        z = sim.layout.terrain.height_at(sim.peds.pos[:, 0], sim.peds.pos[:, 1])
        ends = [[*sim.peds.pos[k], z[k] + h] for h in SIGHT_HEIGHTS_M for k in range(n)]
        hits = p.rayTestBatch(
            [eye.tolist()] * len(ends), ends, collisionFilterMask=RAY_MASK_WORLD, physicsClientId=sim.client
        )
        seen = np.array([h[0] == sim.scene.pedestrian_ids[i % n] for i, h in enumerate(hits)])
        return seen.reshape(len(SIGHT_HEIGHTS_M), n).any(0)

    def _pick_target(self, sim) -> int | None:
        s = sim.rover.state
        rel = sim.peds.pos - [s.x, s.y]
        dist = np.linalg.norm(rel, axis=1)
        ok = (dist >= SEE_RANGE_M[0]) & (dist <= SEE_RANGE_M[1])
        if not ok.any():
            ok = dist >= 0.8
        if not ok.any():
            return None
        # walking across the line of sight (the velocity component normal to it), and in sight
        los = rel / np.maximum(dist, 1e-9)[:, None]
        across = np.abs(sim.peds.vel[:, 0] * los[:, 1] - sim.peds.vel[:, 1] * los[:, 0])
        weight = np.where(ok, (0.3 + across) * np.where(self.in_sight(sim), 10.0, 1.0), 0.0)
        return int(self.rng.choice(len(weight), p=weight / weight.sum()))

    def _bearing(self, sim, k: int) -> tuple[float, float]:
        s = sim.rover.state
        dx, dy = sim.peds.pos[k] - [s.x, s.y]
        return wrap_angle(math.atan2(dy, dx) - s.yaw), math.hypot(dx, dy)

    def _clear_ahead(self, sim) -> bool:
        for k in range(sim.peds.count):
            bearing, dist = self._bearing(sim, k)
            if dist < STOP_AHEAD_M and abs(bearing) < math.radians(70):
                return False
        return True

    def act(self, sim, persons_in_view: int) -> tuple[float, float]:
        s = sim.rover.state
        self.left_s -= self.dt
        if s.blocked and self.backoff_s <= 0:
            self.backoff_s = 0.6
            self.target = None
            self._enter("acquire")
        if self.backoff_s > 0:
            self.backoff_s -= self.dt
            return -0.3, 0.0
        self.unseen_s = 0.0 if persons_in_view else self.unseen_s + self.dt

        if self.mode == "acquire":
            if self.target is None or self.target >= sim.peds.count:
                self.target = self._pick_target(sim)
            if self.target is None:  # nobody in this world: just drive
                self._enter("goal")
                return 0.0, 0.0
            bearing, _ = self._bearing(sim, self.target)
            if abs(bearing) < ACQUIRED_RAD or self.left_s <= 0:
                sight = self.in_sight(sim)
                if sight[self.target]:
                    self._enter(self._choose(NEXT_AFTER_ACQUIRE))
                elif sight.any():  # hidden behind something: turn to one in sight instead
                    self.target = int(self.rng.choice(np.flatnonzero(sight)))
                    self._enter("acquire")
                else:  # nobody in sight: wait facing the hidden one (patrols come back), or move on
                    self._enter(self._choose(NEXT_WHEN_HIDDEN))
                    self.unseen_limit_s = math.inf
                return 0.0, 0.0
            return 0.0, float(np.clip(2.0 * bearing, -MAX_TURN_RADPS, MAX_TURN_RADPS))

        if self.mode in ("hold", "pursue"):
            done = self.left_s <= 0 or (self.mode == "hold" and self.unseen_s >= self.unseen_limit_s)
            if done:
                self._enter(self._choose(NEXT_AFTER_WATCH))
                self.target = None
                return 0.0, 0.0
            linear = self.creep_mps if self._clear_ahead(sim) else 0.0
            if self.mode == "hold":
                return linear, 0.0
            bearing, _ = self._bearing(sim, self.target)
            return linear, float(np.clip(1.5 * bearing, -0.8, 0.8))

        # goal
        if self.left_s <= 0:
            self._enter("acquire")
            return 0.0, 0.0
        dx, dy = sim.goal_xy[0] - s.x, sim.goal_xy[1] - s.y
        heading = wrap_angle(math.atan2(dy, dx) - s.yaw)
        angular = float(np.clip(2.0 * heading, -MAX_TURN_RADPS, MAX_TURN_RADPS))
        linear = 0.6 * max(0.0, math.cos(heading)) ** 2 if self._clear_ahead(sim) else 0.0
        return linear, angular
