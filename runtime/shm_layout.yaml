# The one declaration of every shared-memory block of the AVSN pipeline (docs/runtime.md,
# "The layout"; shapes: docs/architecture.md, "Contracts"). Loaded by avsn.runtime.load_layout, which
# refuses unknown dtypes, bad shapes, duplicate names, a missing writer and a wrong version.
#
# Each block: writer (the one role that writes it), max_age_ms (how old its data may be, measured
# from capture_ns, before a reader treats it as stale), optional slots (default 3), fields.
# A field: dtype (bool, int8..uint64, float16/32/64) and shape ([] for a scalar).
# Every role in `roles` also gets a block status_<role> with the fields of `status_fields`.
version: 1
slots: 3

roles: [sim, frame_acquisition, attention_inference, fusion, rl]

status_fields:
  state: {dtype: int32, shape: [], doc: "0 init, 1 setup, 2 running, 3 waiting (lockstep), 4 stopping, 5 stopped, 6 failed"}
  pid: {dtype: int64, shape: []}
  heartbeat_ns: {dtype: int64, shape: [], doc: "CLOCK_MONOTONIC of the loop's last beat"}
  steps: {dtype: uint64, shape: []}
  loop_rate_hz: {dtype: float32, shape: []}
  loop_p50_ms: {dtype: float32, shape: [], doc: "step duration over the last 256 steps"}
  loop_p99_ms: {dtype: float32, shape: []}
  stale_inputs: {dtype: uint64, shape: [], doc: "steps skipped because a required input was stale or invalid"}
  read_retries: {dtype: uint64, shape: []}
  read_failures: {dtype: uint64, shape: []}
  errors: {dtype: uint64, shape: []}
  last_frame_id: {dtype: int64, shape: []}

blocks:
  camera_raw:
    writer: sim
    max_age_ms: 200
    doc: "the simulated fisheye camera: equidistant, 160 deg across 640 px (avsn.camera_model)"
    fields:
      rgb: {dtype: uint8, shape: [640, 640, 3]}
      depth_m: {dtype: float32, shape: [640, 640], doc: "range along the ray, metres"}
      person_id: {dtype: uint8, shape: [640, 640], doc: "0 nobody, k = pedestrian k (1-based)"}

  fisheye_frame:
    writer: frame_acquisition
    max_age_ms: 200
    doc: "the frame the perception works on, from the sim block, a video file or a cv2 camera"
    fields:
      rgb: {dtype: uint8, shape: [640, 640, 3]}
      depth_m: {dtype: float32, shape: [640, 640]}
      person_id: {dtype: uint8, shape: [640, 640]}
      has_depth: {dtype: bool, shape: [], doc: "depth_m is meaningful (sim only)"}
      has_person_id: {dtype: bool, shape: [], doc: "person_id is meaningful (sim only)"}
      source_kind: {dtype: int32, shape: [], doc: "0 sim block, 1 video file, 2 cv2 camera"}
      source_index: {dtype: int64, shape: [], doc: "frame index in the source"}

  robot_state:
    writer: sim
    max_age_ms: 200
    fields:
      pose: {dtype: float64, shape: [6], doc: "x_m, y_m, z_m, roll, pitch, yaw (rad)"}
      imu: {dtype: float32, shape: [3], doc: "roll, pitch, yaw (rad)"}
      velocities: {dtype: float32, shape: [2], doc: "linear m/s, angular rad/s"}
      goal_xy: {dtype: float32, shape: [2], doc: "metres, world frame"}
      target: {dtype: float32, shape: [2], doc: "distance m, relative azimuth rad"}
      sim_time_s: {dtype: float64, shape: []}

  lidar_scan:
    writer: sim
    max_age_ms: 200
    fields:
      ranges_m: {dtype: float32, shape: [306], doc: "beam k at azimuth -pi + k * 2pi/306"}

  world_truth:
    writer: sim
    max_age_ms: 200
    doc: "ground truth for evaluation; no policy reads it"
    fields:
      ped_xy: {dtype: float32, shape: [3, 2], doc: "metres, padded to avsn.limits.MAX_PEDESTRIANS = 3"}
      ped_vel: {dtype: float32, shape: [3, 2], doc: "m/s, padded to avsn.limits.MAX_PEDESTRIANS = 3"}
      ped_count: {dtype: int32, shape: []}
      closest_dist_m: {dtype: float32, shape: [3], doc: "robot-pedestrian, surface to surface"}
      contact_count: {dtype: int32, shape: [], doc: "robot contacts this step"}
      goal_xy: {dtype: float32, shape: [2]}
      episode: {dtype: int64, shape: []}
      goals_reached: {dtype: int64, shape: []}
      step: {dtype: int64, shape: [], doc: "step within the episode"}

  attention_heatmap:
    writer: attention_inference
    max_age_ms: 1000
    doc: "center-view attention: heatmap in [0,1] and its 192-D density (96 column + 96 row sums)"
    fields:
      heatmap: {dtype: float32, shape: [96, 96]}
      density: {dtype: float32, shape: [192]}

  r1_observation:
    writer: fusion
    max_age_ms: 200
    doc: "the RL observation (paper 3.3.3-3.4)"
    fields:
      fused_image: {dtype: uint8, shape: [96, 96, 3]}
      heat_vector: {dtype: float32, shape: [192]}
      vis_window: {dtype: int32, shape: [], doc: "0..4, window of fused_image"}
      imu: {dtype: float32, shape: [3]}
      target: {dtype: float32, shape: [2]}
      velocities: {dtype: float32, shape: [2]}
      inputs_fresh: {dtype: uint8, shape: [], doc: "bit 0 fisheye_frame, 1 robot_state, 2 attention_heatmap, 3 r1_action (fresh when fused)"}

  r1_action:
    writer: rl
    max_age_ms: 200
    fields:
      action_index: {dtype: int32, shape: [], doc: "0..179, -1 for policies outside the 180-way space"}
      linear_mps: {dtype: float32, shape: []}
      angular_radps: {dtype: float32, shape: []}
      vis_window: {dtype: int32, shape: [], doc: "window for the next frame"}
      pan: {dtype: int8, shape: [], doc: "-1, 0, +1: change applied to the window index"}
      stop_reason: {dtype: int32, shape: [], doc: "0 ok, 1 observation stale, 2 observation invalid, 3 shutting down"}
      answered_frame_id: {dtype: int64, shape: [], doc: "the r1_observation frame this answers (lockstep)"}

  control:
    writer: supervisor
    max_age_ms: 1000
    doc: "run state, lockstep limit, stop requests; per-role view of the supervisor (index = manifest order)"
    fields:
      run_state: {dtype: int32, shape: [], doc: "0 starting, 1 running, 2 stopping, 3 stopped"}
      clock_mode: {dtype: int32, shape: [], doc: "0 realtime, 1 lockstep"}
      stop_request: {dtype: int32, shape: [], doc: "1: every role stops"}
      stop_mask: {dtype: uint64, shape: [], doc: "bit i: role i stops"}
      lockstep_tick_limit: {dtype: int64, shape: [], doc: "lockstep: the clock owner emits frames 0..limit-1 (-1 = no limit)"}
      supervisor_pid: {dtype: int64, shape: []}
      role_pid: {dtype: int64, shape: [32]}
      role_state: {dtype: int32, shape: [32], doc: "supervisor's view: 0 pending, 1 running, 2 backoff, 3 external, 4 stopped, 5 failed"}
      role_restarts: {dtype: int32, shape: [32]}
