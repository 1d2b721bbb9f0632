# The AVSN pipeline in the Inspection world (docs/architecture.md "Data flow"): the default run of
# `avsn-supervisor start`. sim renders the fisheye and drives the rover; frame_acquisition passes
# the camera frame on; fusion rectifies the selected window and builds the observation; rl drives
# with the scripted goal_seek_scan policy (agent/scripted.py: goal-seeking with window scanning,
# NOT the trained agent; the shipped Active Vision policy, `policy: dreamer`, reaches fewer goals per
# < 0.5 m encounter than it: docs/results/curriculum_av/ship_check.py, README there). attention_inference runs the shipped attention model on the center
# window at 5 Hz; fusion adds its heatmap to the observation.
# `avsn-supervisor start --config configs/run_bench_graph.yaml` runs the benchmark graph instead.
clock: realtime          # or lockstep: reproducible, as fast as the pipeline computes

roles:
  - name: sim
    kind: sim
    rate_hz: 10
    expected_hz: 10      # the status table flags a role writing below 90 % of this
    heartbeat_s: 0.5     # a fisheye frame takes ~50-70 ms on 2 cores
    startup_timeout_s: 60
    # one layout for the whole run (episodes respawn rover, goal and pedestrians in it): every
    # rebuild of a pybullet world leaks ~0.9 MB that no API gives back (docs/benchmarks.md
    # "Memory over time"); world_seed: null builds a new layout every episode
    params: {world: inspection, seed: 0, world_seed: 0}
  - name: frame_acquisition
    kind: frame_acquisition
    expected_hz: 10
    heartbeat_s: 0.5
    params: {source: sim}
  - name: attention_inference
    kind: attention_inference
    expected_hz: 5       # a heatmap every model_period_s
    heartbeat_s: 0.5
    startup_timeout_s: 60
    params: {detector: auto, model_period_s: 0.2, seed: 0}
  - name: fusion
    kind: fusion
    expected_hz: 10
    heartbeat_s: 0.5
    startup_timeout_s: 60
    params: {detector: auto, depth: auto, seed: 0}
  - name: rl
    kind: rl
    expected_hz: 10
    heartbeat_s: 0.5
    startup_timeout_s: 60
    params: {policy: goal_seek_scan}

restart: {max_restarts: 3, window_s: 60, backoff_initial_s: 0.5, backoff_max_s: 5}
