"""Typed configuration of the simulator (loaded with avsn.config from YAML).

Defaults carry the paper's constants: reward (section 3.3.1, eq. 5 and 6),
episode timing (3.3.1: 6000 steps; 4: 207 s goal timeout), the 306-beam LiDAR
(3.6) and the camera of avsn.camera_model. A world (section 3.3.2) is one YAML file
under ``avsn/sim/worlds/`` parsed into :class:`WorldConfig`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import field
from typing import Literal

from avsn.limits import LIDAR_BEAMS

ObstacleKind = Literal["tank", "pipe", "container", "rack", "wall", "debris", "barrier", "stack", "rock"]


def _check(cond: bool, message: str) -> None:
    if not cond:
        raise ValueError(message)


def _check_range(name: str, pair: tuple[float, float], lo: float = 0.0) -> None:
    _check(
        lo <= pair[0] <= pair[1],
        f"{name} must be [min, max] with {lo} <= min <= max, got {list(pair)}",
    )


@dataclasses.dataclass(frozen=True)
class TerrainConfig:
    """Height grid over the whole world; turned into a triangle mesh."""

    resolution_m: float = 1.0  # grid spacing; modest so the renderer stays cheap
    slope_deg: tuple[float, float] = (0.0, 0.0)  # planar tilt along x and y
    bumps_amplitude_m: float = 0.0  # amplitude of smooth random bumps
    bumps_wavelength_m: float = 8.0
    color: tuple[float, float, float] = (0.55, 0.52, 0.45)
    textured: bool = True  # a seeded blotch-and-grain texture, so the ground shows motion and edges
    texture_tile_m: float = 4.0

    def __post_init__(self):
        _check(self.texture_tile_m > 0, "terrain.texture_tile_m must be > 0")
        _check(self.resolution_m > 0, f"terrain.resolution_m must be > 0, got {self.resolution_m}")
        _check(self.bumps_amplitude_m >= 0, "terrain.bumps_amplitude_m must be >= 0")
        _check(self.bumps_wavelength_m > 0, "terrain.bumps_wavelength_m must be > 0")
        _check(all(abs(s) < 30 for s in self.slope_deg), "terrain.slope_deg must be within +-30 deg")


@dataclasses.dataclass(frozen=True)
class ObstacleGroup:
    """``count`` obstacles of one kind at full density, sizes drawn uniformly from the ranges."""

    kind: ObstacleKind
    count: int
    size_m: tuple[float, float] = (0.5, 1.5)  # footprint length (or diameter) range
    height_m: tuple[float, float] = (0.5, 2.0)
    inside_goal_area: bool = True  # may be placed inside the goal area
    axis_aligned: bool = False  # walls and barriers of corridors

    def __post_init__(self):
        _check(self.count >= 0, f"obstacle count must be >= 0, got {self.count}")
        _check_range("size_m", self.size_m, 0.05)
        _check_range("height_m", self.height_m, 0.05)


@dataclasses.dataclass(frozen=True)
class PedestrianConfig:
    """Scripted patrol actors (section 3.3.2)."""

    count: int = 3
    routes: int = 3  # patrol routes generated; each pedestrian walks its own
    waypoints_per_route: int = 4
    route_style: Literal["loop", "cross"] = "loop"  # cross: every leg passes the goal-area center
    speed_mps: tuple[float, float] = (1.0, 1.3)
    radius_m: float = 0.25  # collision capsule radius (shoulders)
    height_m: float = 1.75
    react_to_robot: bool = False  # the paper's actors do not yield

    def __post_init__(self):
        _check(self.count >= 0, f"pedestrians.count must be >= 0, got {self.count}")
        # the limit of the blocks (avsn.limits.MAX_PEDESTRIANS) is checked where a world is loaded
        # (avsn.sim.layout.check_world), so the error can name the file
        _check(
            self.count <= self.routes,
            f"pedestrians.count ({self.count}) exceeds the number of patrol routes ({self.routes})",
        )
        _check(self.waypoints_per_route >= 2, "pedestrians.waypoints_per_route must be >= 2")
        _check_range("pedestrians.speed_mps", self.speed_mps, 0.05)
        _check(self.radius_m > 0, "pedestrians.radius_m must be > 0")


@dataclasses.dataclass(frozen=True)
class CurriculumConfig:
    """Knobs of the paper's curriculum (section 3.5)."""

    density_scale: float = 1.0  # multiplies every obstacle group's count
    pedestrians: int | None = None  # active pedestrians, 0..world count; None = all
    # goals at most this far from where the rover stands (near goals first); None = anywhere in the
    # goal area. Checked against the episode's goal_min_distance_m where both are known (Simulator).
    goal_max_distance_m: float | None = None

    def __post_init__(self):
        _check(self.density_scale >= 0, f"curriculum.density_scale must be >= 0, got {self.density_scale}")
        _check(self.pedestrians is None or self.pedestrians >= 0, "curriculum.pedestrians must be >= 0")
        _check(
            self.goal_max_distance_m is None or self.goal_max_distance_m > 0,
            f"curriculum.goal_max_distance_m must be > 0 m or null, got {self.goal_max_distance_m}",
        )


@dataclasses.dataclass(frozen=True)
class WorldConfig:
    """One world: its extent, terrain, obstacles, pedestrians and goal area."""

    name: str
    size_m: tuple[float, float] = (30.0, 30.0)  # world extent, centered on the origin
    goal_area_m: tuple[float, float] = (20.0, 20.0)  # centered; goals and patrols lie inside
    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    obstacles: tuple[ObstacleGroup, ...] = ()
    pedestrians: PedestrianConfig = field(default_factory=PedestrianConfig)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    boundary_wall_height_m: float = 0.6
    sky_color: tuple[float, float, float] = (0.70, 0.80, 0.92)

    def __post_init__(self):
        _check(bool(self.name), "name must not be empty")
        _check(min(self.size_m) >= 6, f"size_m must be at least 6 m each way, got {list(self.size_m)}")
        _check(
            0 < self.goal_area_m[0] <= self.size_m[0] - 2 and 0 < self.goal_area_m[1] <= self.size_m[1] - 2,
            f"goal_area_m {list(self.goal_area_m)} must fit in size_m {list(self.size_m)} with 1 m margin",
        )
        cp = self.curriculum.pedestrians
        _check(
            cp is None or cp <= self.pedestrians.count,
            f"curriculum.pedestrians ({cp}) exceeds the world's pedestrian count ({self.pedestrians.count})",
        )

    @property
    def active_pedestrians(self) -> int:
        cp = self.curriculum.pedestrians
        return self.pedestrians.count if cp is None else cp


@dataclasses.dataclass(frozen=True)
class RoverConfig:
    """Leo-Rover-like skid steer: kinematic on terrain (see docs/sim.md for why)."""

    length_m: float = 0.447  # body footprint (x)
    width_m: float = 0.433  # track width incl. wheels (y)
    wheelbase_m: float = 0.359
    wheel_radius_m: float = 0.065
    body_height_m: float = 0.19
    clearance_m: float = 0.065
    max_linear_mps: float = 0.7
    min_linear_mps: float = -0.5
    max_angular_radps: float = 3.0
    max_linear_accel_mps2: float = 1.5
    max_angular_accel_radps2: float = 6.0
    camera_height_m: float = 0.35  # above the ground at the rover's center
    camera_forward_m: float = 0.15
    lidar_height_m: float = 0.40

    def __post_init__(self):
        _check(self.length_m > 0 and self.width_m > 0, "rover footprint must be positive")
        _check(self.min_linear_mps <= 0 <= self.max_linear_mps, "rover linear limits must bracket 0")
        _check(
            self.max_linear_accel_mps2 > 0 and self.max_angular_accel_radps2 > 0, "accel limits must be > 0"
        )


@dataclasses.dataclass(frozen=True)
class CameraConfig:
    """Rendering. Intrinsics are fixed by avsn.camera_model (the contract)."""

    renderer: Literal["tiny", "egl"] = "tiny"
    near_m: float = 0.05
    far_m: float = 40.0
    # Cube-face focal lengths relative to the fisheye's own (229.18 px/rad). The
    # front face covers theta < 45 deg, where the windows are; a pinhole face
    # samples its edges 2x denser than its center, so the side faces (the
    # periphery) can be coarser. TinyRenderer's cost is per pixel: these two
    # numbers set the fisheye's frame rate (docs/sim.md has the figures).
    fisheye_front_scale: float = 0.7
    fisheye_side_scale: float = 0.45

    def __post_init__(self):
        _check(0 < self.near_m < self.far_m, "camera: need 0 < near_m < far_m")
        _check(
            0.1 <= self.fisheye_front_scale <= 2 and 0.1 <= self.fisheye_side_scale <= 2,
            "camera: fisheye face scales must be within 0.1..2",
        )


@dataclasses.dataclass(frozen=True)
class LidarConfig:
    beams: int = LIDAR_BEAMS  # the blocks and the baseline's costmap are sized for it
    max_range_m: float = 12.0
    min_range_m: float = 0.05


@dataclasses.dataclass(frozen=True)
class RewardConfig:
    """Equation (5) and (6) of the paper, plus the -0.02 pan penalty of section 3.4."""

    alpha: float = 2.0  # progress
    beta: float = 0.03  # heading alignment
    gamma: float = 0.015  # velocity
    delta: float = 1.8  # spin penalty
    epsilon: float = 0.008  # time penalty
    kappa: float = 0.3  # alignment bonus
    aligned_rad: float = 0.7853981633974483  # pi/4
    goal_reward: float = 100.0
    goal_radius_m: float = 0.3
    proxemic_zones_m: tuple[float, ...] = (0.5, 0.8, 1.2)
    proxemic_penalties: tuple[float, ...] = (25.0, 8.0, 2.0)
    pan_penalty: float = 0.02

    def __post_init__(self):
        _check(
            len(self.proxemic_zones_m) == len(self.proxemic_penalties),
            "proxemic_zones_m and proxemic_penalties must have the same length",
        )
        _check(list(self.proxemic_zones_m) == sorted(self.proxemic_zones_m), "proxemic zones must ascend")


@dataclasses.dataclass(frozen=True)
class EpisodeConfig:
    mode: Literal["train", "eval"] = "train"
    control_hz: float = 10.0
    physics_hz: float = 240.0
    pedestrian_hz: float = 30.0  # social-force update rate (sub-steps of the control step)
    max_steps: int | None = 6000  # training episodes end here (truncation); None = never
    goal_timeout_s: float | None = 207.0  # respawn robot and pedestrians after this
    goal_min_distance_m: float = 2.0
    goal_clearance_m: float = 0.6

    def __post_init__(self):
        _check(
            self.control_hz > 0 and self.physics_hz >= self.control_hz, "physics_hz must be >= control_hz > 0"
        )
        _check(self.pedestrian_hz > 0, "pedestrian_hz must be > 0")


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Everything one simulator instance needs besides the world."""

    rover: RoverConfig = field(default_factory=RoverConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    episode: EpisodeConfig = field(default_factory=EpisodeConfig)
