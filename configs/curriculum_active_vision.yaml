# The Active Vision agent's curriculum (paper 3.5), run by
#   avsn-train curriculum --config configs/curriculum_active_vision.yaml --logdir ../data/runs/av
# One policy throughout: the joint 180-action coupling (5 speeds x 12 headings x 3 pans) never
# changes; weights, optimizer and replay carry from stage to stage. Stages: Inspection with near
# point goals and few obstacles; point goals anywhere; then the full obstacle set; then one, two,
# three pedestrians; then Island; then Construction. A stage ends on its criterion or at its step
# cap (docs/agent.md, "The curriculum"). The issue's budget is 16 h of this 2-core machine (~15 env
# steps/s without the attention model, ~12 with it). Attempts 1-5 spent 13.2 h of it reaching the end
# of stage 2 (goals), so the caps of the six stages after it were cut from 580k env steps to 95k to
# fit the 2.8 h left, and their plateau windows with them (docs/results/curriculum_av/README.md).
# The guide drives one environment in every stage after goals too: a run that went on from the goals
# milestone without it (empty replay, so no guided steps left to imitate) stopped turning within
# 20k env steps of obstacles (turns_toward 0.35, 0 goals in the yardstick; attempt 5's README).
train_preset: avsn
env_modules: [avsn.envs]
env_kwargs:
  camera: fast          # the simulator renders the selected window (the fisheye path is 6x slower)
  detector: sim         # in sim, person boxes come from the renderer's segmentation (paper 3.3)
  depth: sim
  heat: attention       # the shipped attention model on the center window at 5 Hz
  mode: train           # 6000-step episodes, 207 s goal timeouts with respawn
stages:
  # Before any pedestrian appears the attention heat has nobody to predict: the first three stages
  # run without the model (heat all zero), which makes them 5x faster and identical for every
  # ablation (they branch from the end of stage 3). Without the model the environment workers
  # leave the second core idle, so the learner takes both (1.65x faster updates: docs/agent.md).
  # Near goals first (2-5 m from the rover): a goal is then tens of steps of straight driving away,
  # so the +100 of reaching it is seen early and often. With goals anywhere in the 20 x 20 m area
  # (10 m on average) a policy that has not yet learned to steer meets one every few hundred
  # attempts: attempt 3 reached 3 goals in 39 attempts of stage 1 in 120k steps and learned to stop
  # turning (the spin penalty, 18 per radian turned) instead of to steer (docs/agent.md). Even at
  # 2-5 m the random policy reaches none in 3000 steps, so a scripted guide (goal_seek_scan) drives
  # one of the four environments in this stage: its goals teach the world model what a goal pays;
  # they count neither toward the criterion nor in the learning curve (agent/guide.py).
  # Attempt 4 ran this stage for 76k env steps and did not learn to reach goals: the critic came to
  # value the agent's states like the guide's (docs/agent.md, "What attempt 4 did").
  - name: near_goals
    env: avsn/Inspection-v0
    env_kwargs: {density_scale: 0.3, num_pedestrians: 0, heat: none, goal_max_distance_m: 5.0}
    advance: {success: {attempts: 30, at_least: 0.6}}
    max_steps: 120000
    learner_threads: 2
    guide: {policy: goal_seek_scan, envs: 1}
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
    max_steps: 20000    # was 80000
    learner_threads: 2
    guide: {policy: goal_seek_scan, envs: 1}
    branch: true        # YOLO+Depth and No Social Nav start from here (branches/2_obstacles)
  - name: ped1
    env: avsn/Inspection-v0
    env_kwargs: {num_pedestrians: 1}
    advance:
      success: {attempts: 30, at_least: 0.6}
      plateau: {window_steps: 5000, min_gain: 0.002, min_steps: 10000}
    max_steps: 15000    # was 80000
    guide: {policy: goal_seek_scan, envs: 1}
  - name: ped2
    env: avsn/Inspection-v0
    env_kwargs: {num_pedestrians: 2}
    advance:
      success: {attempts: 30, at_least: 0.6}
      plateau: {window_steps: 5000, min_gain: 0.002, min_steps: 10000}
    max_steps: 15000    # was 80000
    guide: {policy: goal_seek_scan, envs: 1}
  - name: ped3
    env: avsn/Inspection-v0
    env_kwargs: {num_pedestrians: 3}
    advance:
      plateau: {window_steps: 5000, min_gain: 0.002, min_steps: 10000}
    max_steps: 15000    # was 100000
    guide: {policy: goal_seek_scan, envs: 1}
  - name: island
    env: avsn/Island-v0
    advance:
      plateau: {window_steps: 5000, min_gain: 0.002, min_steps: 10000}
    max_steps: 15000    # was 120000
    guide: {policy: goal_seek_scan, envs: 1}
  - name: construction
    env: avsn/Construction-v0
    advance:
      plateau: {window_steps: 5000, min_gain: 0.002, min_steps: 10000}
    max_steps: 15000    # was 120000
    guide: {policy: goal_seek_scan, envs: 1}
