"""Parameters of the Nav2-like baseline, with Nav2's documented defaults (paper section 3.6).

Sources (docs.nav2.org, configuration guide): inflation layer, Smac 2D planner, Regulated Pure
Pursuit, the simple progress checker and the behavior server (spin, wait, back up). Where Nav2's
plugin default and its packaged ``nav2_params.yaml`` differ, the comment says which one we use.
Loaded with :mod:`avsn.config` (``from_dict(Nav2Params, {...})``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import field


@dataclasses.dataclass(frozen=True)
class CostmapParams:
    resolution_m: float = 0.05  # Nav2 costmap default cell size
    # Global costmap: a rolling window around the robot built from accumulated scans (no static map:
    # the policy reads only the LiDAR and the given pose). 32 m covers every goal of a 20 x 20 m goal
    # area from anywhere in it; the window re-centres when the robot is recenter_m from its centre.
    global_size_m: float = 32.0
    recenter_m: float = 4.0
    # Local costmap (controller collision checks): Nav2's default rolling 3 m x 3 m window.
    local_size_m: float = 3.0
    # Obstacle layer: returns are marked up to obstacle_max_range_m (nav2_params.yaml's 2.5 m: on
    # sloped terrain a planar scan meets the ground a few metres out, and those returns would wall
    # off the map); every beam clears up to its return, and a beam without a return clears to
    # raytrace_max_range_m = the scanner's full 12 m, so no ghost of a passing pedestrian stays.
    obstacle_max_range_m: float = 2.5
    raytrace_max_range_m: float = 12.0
    lidar_max_range_m: float = 12.0  # a reading at (or beyond) this is "no return"
    # Inflation layer: formula and radius as Nav2. cost_scaling_factor: the plugin default is 10.0;
    # nav2_bringup's nav2_params.yaml (what a Nav2 user starts from) uses 3.0, which we use.
    inflation_radius_m: float = 0.55
    cost_scaling_factor: float = 3.0
    # Robot footprint (the rover's 0.447 m x 0.433 m body): inscribed radius = 0.2165 m.
    footprint_length_m: float = 0.447
    footprint_width_m: float = 0.433


@dataclasses.dataclass(frozen=True)
class PlannerParams:
    """Smac 2D (cost-aware 8-connected A*)."""

    cost_travel_multiplier: float = 2.0  # Smac 2D default
    tolerance_m: float = 0.125  # Smac 2D default: end of path may be this far from the goal
    allow_unknown: bool = True  # Smac 2D default
    max_iterations: int = 1_000_000  # Smac 2D default
    replan_hz: float = 1.0  # nav2_bt_navigator's default tree replans at 1 Hz
    # Smac's downsample_costmap / downsampling_factor (default false / 1): plan on coarser cells.
    downsampling_factor: int = 2


@dataclasses.dataclass(frozen=True)
class ControllerParams:
    """Regulated Pure Pursuit, documented defaults."""

    desired_linear_vel: float = 0.5
    lookahead_dist: float = 0.6
    rotate_to_heading_angular_vel: float = 1.8
    use_rotate_to_heading: bool = True
    rotate_to_heading_min_angle: float = 0.785
    max_angular_accel: float = 3.2
    min_approach_linear_velocity: float = 0.05
    approach_velocity_scaling_dist: float = 0.6
    use_collision_detection: bool = True
    max_allowed_time_to_collision_up_to_carrot: float = 1.0
    use_regulated_linear_velocity_scaling: bool = True
    regulated_linear_scaling_min_radius: float = 0.9
    regulated_linear_scaling_min_speed: float = 0.25
    use_cost_regulated_linear_velocity_scaling: bool = True
    cost_scaling_dist: float = 0.6
    cost_scaling_gain: float = 1.0
    allow_reversing: bool = False
    # Reverse variant: drive the path backwards when it starts behind the robot. Hysteresis (rad)
    # on the carrot's bearing keeps the direction from flipping every step.
    reverse_enter_angle: float = 1.75  # ~100 deg: switch to reverse beyond this
    reverse_exit_angle: float = 1.40  # ~80 deg: back to forward below this
    control_hz: float = 10.0


@dataclasses.dataclass(frozen=True)
class RecoveryParams:
    """Progress checker and behavior server (spin, wait, back up), Nav2 defaults."""

    required_movement_radius_m: float = 0.5  # SimpleProgressChecker
    movement_time_allowance_s: float = 10.0
    spin_dist_rad: float = 1.57  # default behavior tree
    spin_max_rotational_vel: float = 1.0  # behavior server
    spin_min_rotational_vel: float = 0.4
    rotational_acc_lim: float = 3.2
    wait_s: float = 5.0  # default behavior tree
    backup_dist_m: float = 0.30  # default behavior tree
    backup_speed_mps: float = 0.05
    simulate_ahead_time_s: float = 2.0  # behavior server collision look-ahead
    behavior_timeout_s: float = 10.0  # time_allowance of spin and back up in the default tree


@dataclasses.dataclass(frozen=True)
class Nav2Params:
    costmap: CostmapParams = field(default_factory=CostmapParams)
    planner: PlannerParams = field(default_factory=PlannerParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    recovery: RecoveryParams = field(default_factory=RecoveryParams)
