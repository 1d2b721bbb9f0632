# The simulator alone: the sim role publishes camera_raw, robot_state, lidar_scan and world_truth
# at the paper's 10 Hz control rate. With no rl role there is no r1_action, so the rover stands
# while the pedestrians walk; `--except rl` creates r1_action for a driver attached by hand.
clock: realtime

roles:
  - name: sim
    kind: sim
    rate_hz: 10
    heartbeat_s: 0.5  # a fisheye frame takes ~50-70 ms on these 2 cores
    startup_timeout_s: 60
    params: {world: inspection, seed: 0}

restart: {max_restarts: 3, window_s: 60, backoff_initial_s: 0.5, backoff_max_s: 5}
