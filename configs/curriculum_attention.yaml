# The Attention ablation (paper 4, Table 1): the attention heat, the gaze fixed at the center window.
# fixed_gaze: true makes the pan branch of the 180 actions a no-op that costs nothing: the 60
# speed x heading commands each appear three times (left, hold, right pans act alike), the policy
# keeps the same Discrete(180) head. The gaze differs from stage 1 on, so it trains every stage:
#   avsn-train curriculum --config configs/curriculum_attention.yaml --logdir ../data/runs/attention
train_preset: avsn
env_modules: [avsn.envs]
env_kwargs: {camera: fast, detector: sim, depth: sim, heat: attention, mode: train, fixed_gaze: true}
stages:
  # Before any pedestrian appears the attention heat has nobody to predict: the first three stages
  # run without the model (heat all zero), which makes them 5x faster and identical for every
  # ablation (they branch from the end of stage 3). Without the model the environment workers
  # leave the second core idle, so the learner takes both.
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
    max_steps: 20000
    learner_threads: 2
    guide: {policy: goal_seek_scan, envs: 1}
  - name: ped1
    env: avsn/Inspection-v0
    env_kwargs: {num_pedestrians: 1}
    advance:
      success: {attempts: 30, at_least: 0.6}
      plateau: {window_steps: 5000, min_gain: 0.002, min_steps: 10000}
    max_steps: 15000
    guide: {policy: goal_seek_scan, envs: 1}
  - name: ped2
    env: avsn/Inspection-v0
    env_kwargs: {num_pedestrians: 2}
    advance:
      success: {attempts: 30, at_least: 0.6}
      plateau: {window_steps: 5000, min_gain: 0.002, min_steps: 10000}
    max_steps: 15000
    guide: {policy: goal_seek_scan, envs: 1}
  - name: ped3
    env: avsn/Inspection-v0
    env_kwargs: {num_pedestrians: 3}
    advance:
      plateau: {window_steps: 5000, min_gain: 0.002, min_steps: 10000}
    max_steps: 15000
    guide: {policy: goal_seek_scan, envs: 1}
  - name: island
    env: avsn/Island-v0
    advance:
      plateau: {window_steps: 5000, min_gain: 0.002, min_steps: 10000}
    max_steps: 15000
    guide: {policy: goal_seek_scan, envs: 1}
  - name: construction
    env: avsn/Construction-v0
    advance:
      plateau: {window_steps: 5000, min_gain: 0.002, min_steps: 10000}
    max_steps: 15000
    guide: {policy: goal_seek_scan, envs: 1}
