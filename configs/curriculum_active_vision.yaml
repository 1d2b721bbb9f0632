# The Active Vision agent's curriculum (paper 3.5), run by
#   avsn-train curriculum --config configs/curriculum_active_vision.yaml --logdir ../data/runs/av
# One policy throughout: the joint 180-action coupling (5 speeds x 12 headings x 3 pans) never
# changes; weights, optimizer and replay carry from stage to stage. Stages: Inspection with point
# goals and few obstacles; then the full obstacle set; then one, two, three pedestrians; then
# Island; then Construction. A stage ends on its criterion or at its step cap (docs/agent.md,
# "The curriculum"). The caps add up to 700k env steps: about 14 h at the ~14 env steps/s this
# 2-core machine trains at with heat="attention" (the issue's budget: 16 h).
train_preset: avsn
env_modules: [avsn.envs]
env_kwargs:
  camera: fast          # the simulator renders the selected window (the fisheye path is 6x slower)
  detector: sim         # in sim, person boxes come from the renderer's segmentation (paper 3.3)
  depth: sim
  heat: attention       # the shipped attention model on the center window at 5 Hz
  mode: train           # 6000-step episodes, 207 s goal timeouts with respawn
stages:
  # Before any pedestrian appears the attention heat has nobody to predict: the first two stages
  # run without the model (heat all zero), which makes them 5x faster and identical for every
  # ablation (they branch from the end of stage 2). Without the model the environment workers
  # leave the second core idle, so the learner takes both (1.65x faster updates: docs/agent.md).
  - name: goals
    env: avsn/Inspection-v0
    env_kwargs: {density_scale: 0.3, num_pedestrians: 0, heat: none}
    advance: {success: {attempts: 30, at_least: 0.6}}
    max_steps: 120000
    learner_threads: 2
  - name: obstacles
    env: avsn/Inspection-v0
    env_kwargs: {density_scale: 1.0, num_pedestrians: 0, heat: none}
    advance: {success: {attempts: 30, at_least: 0.6}}
    max_steps: 80000
    learner_threads: 2
    branch: true        # YOLO+Depth and No Social Nav start from here (branches/1_obstacles)
  - name: ped1
    env: avsn/Inspection-v0
    env_kwargs: {num_pedestrians: 1}
    advance:
      success: {attempts: 30, at_least: 0.6}
      plateau: {window_steps: 20000, min_gain: 0.002, min_steps: 40000}
    max_steps: 80000
  - name: ped2
    env: avsn/Inspection-v0
    env_kwargs: {num_pedestrians: 2}
    advance:
      success: {attempts: 30, at_least: 0.6}
      plateau: {window_steps: 20000, min_gain: 0.002, min_steps: 40000}
    max_steps: 80000
  - name: ped3
    env: avsn/Inspection-v0
    env_kwargs: {num_pedestrians: 3}
    advance:
      plateau: {window_steps: 20000, min_gain: 0.002, min_steps: 60000}
    max_steps: 100000
  - name: island
    env: avsn/Island-v0
    advance:
      plateau: {window_steps: 20000, min_gain: 0.002, min_steps: 60000}
    max_steps: 120000
  - name: construction
    env: avsn/Construction-v0
    advance:
      plateau: {window_steps: 20000, min_gain: 0.002, min_steps: 60000}
    max_steps: 120000
