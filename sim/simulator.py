"""The sensor-level simulator API (paper sections 3.3.1, 3.3.2, 4): reset(seed) and step(v, w).

One :class:`Simulator` owns one pybullet ``p.DIRECT`` client with one world.
``step`` advances the rover and the pedestrians by one control period, renders
the requested sensors and returns everything at once: the sensor frame, the
proprioception the policy may read, every reward term, the ground truth (for
evaluation only) and the episode events. No torch, no runtime.

Task: PointNav goals sampled in the free, connected part of the goal area; a
goal within 0.3 m pays R_goal and a new goal is drawn from where the robot
stands; a goal not reached within 207 s respawns robot and pedestrians at
random starts; training episodes are truncated after 6000 steps.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Sequence

import numpy as np

from avsn.quiet_pybullet import import_pybullet
from avsn.sim import geometry2d as g2
from avsn.sim.config import SimConfig, WorldConfig
from avsn.sim.layout import Layout, check_world, generate_layout, load_world, sample_free
from avsn.sim.pedestrians import Pedestrians
from avsn.sim.results import GroundTruth, Proprio, SensorFrame, StepResult
from avsn.sim.reward import RewardTerms, compute_reward
from avsn.sim.rover import Rover, wrap_angle
from avsn.sim.scene import Scene
from avsn.sim.sensors import Cameras, Image, Light, lidar_scan

p = import_pybullet()  # without its "pybullet build time" banner on stdout

SPAWN_TRIES = 500  # random poses tried for the rover's start before giving up
GOAL_TRIES = 1000  # random points tried for a goal before giving up


class NoFreePose(RuntimeError):
    """No pose satisfying the constraints was found: the world is too cluttered for its settings."""

    def __init__(self, where: str, what: str):
        self.where, self.what = where, what
        super().__init__(f"{where}: could not place {what}; the world leaves too little free space")


class Simulator:
    """One world. ``world`` is a built-in name, a YAML path or a :class:`WorldConfig`.

    ``world_seed`` fixes the generated layout; when None the layout follows the
    seed given to :meth:`reset` (same seed, same world, bit for bit).
    ``windows`` are the fast-path windows rendered each step unless a step asks
    for others, ``fisheye`` whether the full fisheye is rendered each step,
    ``window_size_px`` the fast-path window size (160 = the contract's window;
    96 = the agent's observation size, same field of view).
    """

    def __init__(
        self,
        world: str | WorldConfig = "inspection",
        config: SimConfig | None = None,
        world_seed: int | None = None,
        windows: Sequence[int] = (2,),
        fisheye: bool = False,
        window_size_px: int = 160,
    ):
        self.world_cfg = check_world(world) if isinstance(world, WorldConfig) else load_world(world)
        self.cfg = config or SimConfig()
        near = self.world_cfg.curriculum.goal_max_distance_m
        if near is not None and near <= self.cfg.episode.goal_min_distance_m:
            raise ValueError(
                f"world {self.world_cfg.name!r}: curriculum.goal_max_distance_m ({near} m) must exceed "
                f"episode.goal_min_distance_m ({self.cfg.episode.goal_min_distance_m} m)"
            )
        self.world_seed = world_seed
        self.default_windows = tuple(windows)
        self.default_fisheye = fisheye
        self.window_size_px = int(window_size_px)
        self.client = p.connect(p.DIRECT)
        self._files = tempfile.TemporaryDirectory(prefix="avsn_sim_")  # generated texture / mesh files
        if self.cfg.camera.renderer == "egl":
            self._load_egl()
        self.layout: Layout | None = None
        self._episode = -1

    def _load_egl(self) -> None:
        import pkgutil

        loader = pkgutil.get_loader("eglRenderer")
        if loader is None:
            raise RuntimeError("camera.renderer=egl: pybullet's eglRenderer plugin is not installed")
        plugin = p.loadPlugin(loader.get_filename(), "_eglRendererPlugin", physicsClientId=self.client)
        if plugin < 0:
            raise RuntimeError("camera.renderer=egl: loading the eglRenderer plugin failed (no EGL device?)")

    def close(self) -> None:
        if self.client is not None and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = None
        self._files.cleanup()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------ building
    def _build(self, layout_seed: int) -> None:
        if self.layout is not None and self.layout.seed == layout_seed:
            return
        p.resetSimulation(physicsClientId=self.client)
        self.layout = generate_layout(self.world_cfg, layout_seed)
        n_ped = self.world_cfg.active_pedestrians
        self.scene = Scene(
            self.client,
            self.layout,
            self.cfg.rover,
            n_ped,
            layout_seed,
            self._files.name,
            egl=self.cfg.camera.renderer == "egl",
        )
        self.cameras = Cameras(self.client, self.cfg.camera, self.scene.person_lut, self.world_cfg.sky_color)
        self.rover = Rover(self.cfg.rover, self.layout.terrain, self.layout.circles, self.layout.rects)
        self.peds = Pedestrians(
            self.world_cfg.pedestrians, self.layout.routes[:n_ped], self.layout.circles, self.layout.rects
        )
        self._ped_yaw = np.zeros(n_ped)

    # ------------------------------------------------------------ episodes
    def reset(self, seed: int = 0) -> StepResult:
        """Start a new episode; builds the world for ``seed`` unless a world_seed was fixed."""
        self._build(self.world_seed if self.world_seed is not None else seed)
        self.rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xE915]))
        self.reset_seed = int(seed)
        self._episode += 1
        self.goals_reached = 0
        self.time_s = 0.0
        self.steps_since_reset = 0  # the training episode's length: goal-timeout respawns do not reset it
        self._spawn()
        return self._observe(self._zero_reward(), self.default_windows, self.default_fisheye)

    def _spawn(self) -> None:
        self.peds.reset(self.rng)
        for _ in range(SPAWN_TRIES):
            xy = sample_free(self.layout, self.rng)[0]
            yaw = float(self.rng.uniform(-math.pi, math.pi))
            far_from_people = self.peds.count == 0 or np.linalg.norm(self.peds.pos - xy, axis=1).min() > 2.0
            if far_from_people and not self.rover.collides(xy[0], xy[1], yaw):
                break
        else:  # a colliding start would make every later step of the episode meaningless
            raise NoFreePose(
                self._where(),
                f"the rover's start (collision-free, > 2 m from pedestrians; {SPAWN_TRIES} tries)",
            )
        self.rover.place(float(xy[0]), float(xy[1]), yaw)
        self.step_in_episode = 0
        self._new_goal()
        self._sync_scene()

    def _new_goal(self) -> None:
        s = self.rover.state
        cfg = self.cfg.episode
        near = self.world_cfg.curriculum.goal_max_distance_m
        for _ in range(GOAL_TRIES):
            goal = sample_free(self.layout, self.rng)[0]
            dist_m = math.hypot(goal[0] - s.x, goal[1] - s.y)
            if dist_m < cfg.goal_min_distance_m or (near is not None and dist_m > near):
                continue  # most candidates, with near goals: skip the clearance query
            d, _ = g2.point_distances(goal[None], self.layout.circles, self.layout.rects)
            if d.size == 0 or d.min() >= cfg.goal_clearance_m:
                break
        else:
            within = "" if near is None else f" and <= {near} m"
            raise NoFreePose(
                self._where(),
                f"a goal >= {cfg.goal_min_distance_m} m{within} from the rover with {cfg.goal_clearance_m} m "
                f"clearance ({GOAL_TRIES} tries)",
            )
        self.goal_xy = goal
        self.goal_started_s = self.time_s
        self.goal_dist = self._goal_geometry()[0]

    def _where(self) -> str:
        return (
            f"world {self.world_cfg.name!r} (layout seed {self.layout.seed}, reset seed {self.reset_seed}, "
            f"episode {self._episode})"
        )

    def _goal_geometry(self) -> tuple[float, float]:
        s = self.rover.state
        dx, dy = self.goal_xy[0] - s.x, self.goal_xy[1] - s.y
        return math.hypot(dx, dy), wrap_angle(math.atan2(dy, dx) - s.yaw)

    def place_robot(self, x: float, y: float, yaw: float) -> None:
        """Put the rover at (x, y, yaw) on the terrain, at rest (tests, tools, scripted scenarios)."""
        self.rover.place(float(x), float(y), float(yaw))
        self.goal_dist = self._goal_geometry()[0]
        self._sync_scene()

    def place_pedestrians(self, xy: np.ndarray, vel: np.ndarray | None = None) -> None:
        """Set the active pedestrians' positions [N,2] (and velocities)."""
        self.peds.pos[:] = np.asarray(xy, dtype=np.float64).reshape(self.peds.count, 2)
        self.peds.vel[:] = (
            0.0 if vel is None else np.asarray(vel, dtype=np.float64).reshape(self.peds.count, 2)
        )
        self._sync_scene()

    def set_goal(self, xy) -> None:
        self.goal_xy = np.asarray(xy, dtype=np.float64)
        self.goal_started_s = self.time_s
        self.goal_dist = self._goal_geometry()[0]

    def observe(self, windows: Sequence[int] | None = None, fisheye: bool | None = None) -> StepResult:
        """Sensors and ground truth of the current state, without advancing time (zero reward)."""
        return self._observe(
            self._zero_reward(),
            self.default_windows if windows is None else windows,
            self.default_fisheye if fisheye is None else fisheye,
        )

    # ------------------------------------------------------------ stepping
    def step(
        self,
        linear_mps: float,
        angular_radps: float,
        panned: bool = False,
        windows: Sequence[int] | None = None,
        fisheye: bool | None = None,
    ) -> StepResult:
        """One control period under (linear, angular); ``panned`` = a non-zero pan was chosen."""
        ep = self.cfg.episode
        period = 1.0 / ep.control_hz
        n_ped = max(1, round(ep.pedestrian_hz / ep.control_hz))
        robot_xy = np.array([self.rover.state.x, self.rover.state.y])
        for _ in range(n_ped):
            self.peds.step(period / n_ped, robot_xy)
        self.rover.step(float(linear_mps), float(angular_radps), period, ep.physics_hz)
        self.time_s += period
        self.step_in_episode += 1
        self.steps_since_reset += 1

        prev = self.goal_dist
        dist, heading = self._goal_geometry()
        reached = dist <= self.cfg.reward.goal_radius_m
        s = self.rover.state
        ped_d = self._pedestrian_distances()
        reward = compute_reward(
            prev, dist, heading, s.linear, s.angular, ped_d, panned, reached, self.cfg.reward
        )
        self.goal_dist = dist
        timed_out = False
        if reached:
            self.goals_reached += 1
            self._new_goal()
        elif ep.goal_timeout_s is not None and self.time_s - self.goal_started_s >= ep.goal_timeout_s - 1e-9:
            timed_out = True
            self._episode += 1
            self._spawn()
        # a training episode is max_steps control steps from reset(), whatever respawns happen in it
        # (counting from the last respawn, an agent that keeps timing out would never be truncated)
        truncated = ep.mode == "train" and ep.max_steps is not None and self.steps_since_reset >= ep.max_steps
        self._sync_scene()
        out = self._observe(
            reward,
            self.default_windows if windows is None else windows,
            self.default_fisheye if fisheye is None else fisheye,
        )
        out.goal_reached, out.timed_out, out.truncated = reached, timed_out, truncated
        return out

    def _pedestrian_distances(self) -> np.ndarray:
        if self.peds.count == 0:
            return np.zeros(0)
        circles = np.concatenate(
            [self.peds.pos, np.full((self.peds.count, 1), self.world_cfg.pedestrians.radius_m)], 1
        )
        return g2.rect_circle_distance(self.rover.state.footprint(self.cfg.rover), circles)

    def _sync_scene(self) -> None:
        s = self.rover.state
        self.scene.set_rover_pose(s.x, s.y, s.z, s.roll, s.pitch, s.yaw)
        if self.peds.count:
            speed = np.linalg.norm(self.peds.vel, axis=1)
            moving = speed > 0.05
            self._ped_yaw[moving] = np.arctan2(self.peds.vel[moving, 1], self.peds.vel[moving, 0])
            z = self.layout.terrain.height_at(self.peds.pos[:, 0], self.peds.pos[:, 1])
            self.scene.set_pedestrian_poses(self.peds.pos, z, self._ped_yaw)
        p.performCollisionDetection(physicsClientId=self.client)  # refresh bounding boxes for the rays

    def rover_rotation(self) -> np.ndarray:
        s = self.rover.state
        quat = p.getQuaternionFromEuler([s.roll, s.pitch, s.yaw])
        return np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Camera eye [3] and body rotation [3,3] in the world frame."""
        s, c = self.rover.state, self.cfg.rover
        rot = self.rover_rotation()
        eye = np.array([s.x, s.y, s.z]) + rot @ np.array([c.camera_forward_m, 0.0, c.camera_height_m])
        return eye, rot

    def render_windows(
        self, indices: Sequence[int], size_px: int | None = None, light: Light | None = None
    ) -> dict[int, Image]:
        """Pinhole windows ``indices`` at ``size_px`` (default: the fast-path size); same field of view
        at every size, so a 160 px window is the contract's window whatever the fast path uses.
        ``light`` (optional, data generation) overrides the renderer's default lighting."""
        eye, rot = self.camera_pose()
        size = self.window_size_px if size_px is None else int(size_px)
        return {
            int(k): self.cameras.render_window(eye, rot, int(k), size, light) for k in dict.fromkeys(indices)
        }

    def render_fisheye(self, light: Light | None = None) -> Image:
        eye, rot = self.camera_pose()
        return self.cameras.render_fisheye(eye, rot, light)

    def scan_lidar(self) -> np.ndarray:
        s = self.rover.state
        rot = self.rover_rotation()
        origin = np.array([s.x, s.y, s.z]) + rot @ np.array([0.0, 0.0, self.cfg.rover.lidar_height_m])
        return lidar_scan(self.client, origin, rot, self.cfg.lidar)

    def _observe(self, reward: RewardTerms, windows, fisheye: bool) -> StepResult:
        s = self.rover.state
        frame = SensorFrame(
            windows=self.render_windows(windows) if windows else {},
            fisheye=self.render_fisheye() if fisheye else None,
            lidar_m=self.scan_lidar(),
        )
        dist, heading = self._goal_geometry()
        proprio = Proprio(
            imu=np.array([s.roll, s.pitch, s.yaw], np.float32),
            velocities=np.array([s.linear, s.angular], np.float32),
            target=np.array([dist, heading], np.float32),
        )
        ped_d = self._pedestrian_distances()
        truth = GroundTruth(
            time_s=self.time_s,
            step=self.step_in_episode,
            episode=self._episode,
            goals_reached=self.goals_reached,
            robot_pose=np.array([s.x, s.y, s.z, s.roll, s.pitch, s.yaw]),
            goal_xy=np.array(self.goal_xy, dtype=np.float64),
            ped_xy=self.peds.pos.copy(),
            ped_vel=self.peds.vel.copy(),
            ped_dist_m=ped_d,
            ped_contact=ped_d <= 0.0,
            blocked=s.blocked,
        )
        return StepResult(frame, proprio, reward, truth)

    @staticmethod
    def _zero_reward() -> RewardTerms:
        return RewardTerms(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
