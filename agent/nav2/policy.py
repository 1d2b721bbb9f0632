"""The Nav2-like baseline as a :class:`~avsn.agent.policy.Policy` (paper section 3.6).

What Nav2's default navigate-to-pose-with-replanning-and-recovery tree does, at our control rate:
each step the rolling obstacle layer takes the scan; the global costmap is inflated and the path
replanned at ``replan_hz`` (and at once for a new goal); Regulated Pure Pursuit tracks the path on
the local 3 m costmap; when planning fails, the controller finds its arc blocked for a second, or
the progress checker sees no progress, the next recovery of the round robin runs (clear costmaps,
spin, wait, back up). Localization is the given pose, as AMCL on a known map would give Nav2.
Pedestrians are obstacles in the scan like any other. The camera is not used: ``vis_window``
stays at the centre window.

Variants: ``nav2`` (forward only: rotate to heading) and ``nav2_reverse`` (RPP ``allow_reversing``:
a path that starts behind the robot is driven backwards).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from avsn import action_codec as codec
from avsn.agent.policy import Policy
from avsn.command import Command
from avsn.config import from_dict

from .controller import CollisionImminent, RegulatedPurePursuit
from .costmap import LETHAL, Costmap, RollingObstacleGrid, inflate
from .params import Nav2Params
from .planner import GoalBlocked, Plan, PlanningError, Smac2DPlanner, downsample
from .recoveries import ROUND_ROBIN, BackUp, Behavior, ClearCostmaps, ProgressChecker

log = logging.getLogger(__name__)

RESPAWN_JUMP_M = 1.0  # a pose jump larger than this in one step is a respawn: forget the map
BLOCKED_ARC_S = 1.0  # the controller's arc stays blocked this long: a controller failure
# Contact layer: a commanded translation that the pose does not follow means the rover pushes
# against something below the scan plane (the planar LiDAR at 0.40 m misses low pipes); the strip
# ahead of the bumper is then marked lethal in a layer the LiDAR's ray tracing does not clear.
CONTACT_MIN_CMD_MPS = 0.04
CONTACT_STEPS = 3  # judged over this many steps (acceleration from rest is not a contact)
CONTACT_MOVED_FRACTION = 0.2  # moved less than this share of the commanded distance: blocked
CONTACT_GAP_M = 0.10  # marks start this far ahead of the bumper: the start cell stays plannable
CONTACT_DEPTH_M = 0.10
MAX_CONTACT_POINTS = 20000
# A goal inside marked cells (on hills the planar scan meets rising ground, and those returns look
# like a wall ahead) is approached anyway: plan to the nearest free cell within this radius. Coming
# closer, the beams reach further up the slope and clear the earlier marks.
BLOCKED_GOAL_TOLERANCE_M = 1.0


@dataclasses.dataclass
class Nav2Stats:
    plans: int = 0
    plan_failures: int = 0
    collision_stops: int = 0
    recoveries: dict[str, int] = dataclasses.field(default_factory=dict)


class Nav2Policy(Policy):
    name = "nav2"
    inputs = ("lidar_m", "pose", "goal_xy", "sim_time_s")

    def __init__(self, params: Nav2Params | Mapping | None = None, allow_reversing: bool = False):
        super().__init__()
        if params is None:
            params = Nav2Params()
        elif not isinstance(params, Nav2Params):
            params = from_dict(Nav2Params, dict(params))
        ctrl = dataclasses.replace(params.controller, allow_reversing=allow_reversing)
        self.params = dataclasses.replace(params, controller=ctrl)
        self.grid = RollingObstacleGrid(self.params.costmap)
        self.planner = Smac2DPlanner(self.params.planner)
        self.controller = RegulatedPurePursuit(self.params.controller)
        self.progress = ProgressChecker(self.params.recovery)
        self.stats = Nav2Stats()
        self.reset()

    # ------------------------------------------------------------------ episode
    def reset(self) -> None:
        super().reset()
        self.grid.reset()
        self.controller.reset()
        self.progress.reset()
        self.plan: Plan | None = None
        self.goal: np.ndarray | None = None
        self.last_plan_t = -math.inf
        self.last_xy: np.ndarray | None = None
        self.blocked_since: float | None = None
        self.behavior: Behavior | None = None
        self.recovery_index = 0
        self.history: list[tuple[np.ndarray, float]] = []  # (pose, commanded linear) of recent steps
        self.contacts = np.zeros((0, 2))  # world points of the contact layer

    def _new_goal(self, goal: np.ndarray, t: float) -> None:
        self.goal = goal
        self.plan = None
        self.last_plan_t = -math.inf
        self.behavior = None
        self.blocked_since = None
        self.progress.reset()
        self.controller.reset()

    # ------------------------------------------------------------------ one step
    def act(self, inputs: Mapping[str, Any]) -> Command:
        pose = np.asarray(inputs["pose"], np.float64)
        goal = np.asarray(inputs["goal_xy"], np.float64)
        t = float(inputs["sim_time_s"])
        xy = pose[:2]
        if self.last_xy is not None and np.hypot(*(xy - self.last_xy)) > RESPAWN_JUMP_M:
            self.reset()
        self._mark_contact(pose)
        self.last_xy = xy.copy()
        self.grid.update(pose, np.asarray(inputs["lidar_m"], np.float64))
        if self.goal is None or not np.allclose(goal, self.goal):
            self._new_goal(goal, t)
        v, w = self._drive(pose, t)
        self.history = [*self.history, (pose.copy(), float(v))][-CONTACT_STEPS:]
        return Command(None, float(v), float(w), codec.CENTER_WINDOW, 0)

    def _mark_contact(self, pose: np.ndarray) -> None:
        if len(self.history) < CONTACT_STEPS or isinstance(self.behavior, BackUp):
            return
        cmds = np.array([v for _, v in self.history])
        sign = math.copysign(1.0, cmds[-1])
        if np.any(np.abs(cmds) < CONTACT_MIN_CMD_MPS) or np.any(np.sign(cmds) != sign):
            return
        first = self.history[0][0]
        dt = 1.0 / self.params.controller.control_hz
        moved = sign * ((pose[0] - first[0]) * math.cos(first[5]) + (pose[1] - first[1]) * math.sin(first[5]))
        if moved >= CONTACT_MOVED_FRACTION * np.abs(cmds).sum() * dt:
            return
        c = self.params.costmap
        res = c.resolution_m / 2
        ahead = c.footprint_length_m / 2 + CONTACT_GAP_M
        along = sign * (ahead + np.arange(0.0, CONTACT_DEPTH_M + 1e-9, res))
        across = np.arange(-c.footprint_width_m / 2, c.footprint_width_m / 2 + 1e-9, res)
        a, b = np.meshgrid(along, across)
        cy, sy = math.cos(pose[5]), math.sin(pose[5])
        pts = np.stack([pose[0] + a * cy - b * sy, pose[1] + a * sy + b * cy], -1).reshape(-1, 2)
        self.contacts = np.concatenate([self.contacts, pts])[-MAX_CONTACT_POINTS:]
        self.history = []
        # bumper reflex: back off before replanning around the new marks
        self.stats.recoveries["contact_backup"] = self.stats.recoveries.get("contact_backup", 0) + 1
        self.behavior = BackUp(self.params.recovery, self.params.controller.control_hz)
        self.controller.reset()

    def _with_contacts(self, obstacles: np.ndarray, frame) -> np.ndarray:
        if len(self.contacts) == 0:
            return obstacles
        ix, iy = frame.to_cell(self.contacts)
        ok = frame.inside(ix, iy)
        out = obstacles.copy()
        out[iy[ok], ix[ok]] = LETHAL
        return out

    def _local_costmap(self, xy: np.ndarray) -> Costmap:
        p = self.params.costmap
        margin = 2 * p.inflation_radius_m  # inflate with the obstacles just outside the window too
        obst, frame = self.grid.window(xy, p.local_size_m + margin)
        return Costmap.from_obstacles(self._with_contacts(obst, frame), frame, p)

    def _global_costmap(self) -> Costmap:
        obst, f = downsample(
            self._with_contacts(self.grid.data, self.grid.frame),
            self.grid.frame,
            self.params.planner.downsampling_factor,
        )
        return Costmap(inflate(obst, f.resolution_m, self.params.costmap), f, self.params.costmap)

    def _drive(self, pose: np.ndarray, t: float) -> tuple[float, float]:
        xyyaw = (pose[0], pose[1], pose[5])
        local = self._local_costmap(pose[:2])
        if self.behavior is not None:
            out = self.behavior.step(xyyaw, local)
            if out is not None:
                return out
            self.behavior = None
            self.progress.reset()
            self.last_plan_t = -math.inf  # replan right after a recovery
        if not self.progress.check(pose[:2], t):
            return self._recover(xyyaw, local, "no progress")
        if t - self.last_plan_t >= 1.0 / self.params.planner.replan_hz - 1e-6:
            self.last_plan_t = t
            self.stats.plans += 1
            try:
                costmap = self._global_costmap()
                try:
                    self.plan = self.planner.plan(costmap, pose[:2], self.goal)
                except GoalBlocked:
                    self.plan = self.planner.plan(costmap, pose[:2], self.goal, BLOCKED_GOAL_TOLERANCE_M)
            except PlanningError as err:
                self.stats.plan_failures += 1
                self.plan = None
                return self._recover(xyyaw, local, f"planning failed: {err}")
        if self.plan is None or len(self.plan.xy) < 2:
            return 0.0, 0.0
        try:
            ctrl = self.controller.compute(xyyaw, self.plan.xy, local)
        except CollisionImminent:
            self.stats.collision_stops += 1
            if self.blocked_since is None:
                self.blocked_since = t
                self.last_plan_t = -math.inf  # a new plan may go around what blocks the arc
            elif t - self.blocked_since >= BLOCKED_ARC_S:
                self.blocked_since = None
                return self._recover(xyyaw, local, "controller: collision ahead")
            self.controller.angular = 0.0
            return 0.0, 0.0
        self.blocked_since = None
        return ctrl.linear_mps, ctrl.angular_radps

    def _recover(self, xyyaw, local: Costmap, why: str) -> tuple[float, float]:
        cls = ROUND_ROBIN[self.recovery_index % len(ROUND_ROBIN)]
        self.recovery_index += 1
        self.behavior = cls(self.params.recovery, self.params.controller.control_hz)
        self.stats.recoveries[cls.name] = self.stats.recoveries.get(cls.name, 0) + 1
        log.debug("recovery %s (%s)", cls.name, why)
        self.controller.reset()
        if isinstance(self.behavior, ClearCostmaps):
            self.grid.data[:] = 0
            self.contacts = self.contacts[:0]
        out = self.behavior.step(xyyaw, local)
        if out is None:
            self.behavior = None
            self.progress.reset()
            self.last_plan_t = -math.inf
            return 0.0, 0.0
        return out


def make_nav2(**kwargs) -> Nav2Policy:
    return Nav2Policy(allow_reversing=False, **kwargs)


def make_nav2_reverse(**kwargs) -> Nav2Policy:
    policy = Nav2Policy(allow_reversing=True, **kwargs)
    policy.name = "nav2_reverse"
    return policy
