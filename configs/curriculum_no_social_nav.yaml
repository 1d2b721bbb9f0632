# The No Social Nav ablation (paper 4, Table 1): the full observation (attention heat), no proxemic
# term in the reward (social_reward: false zeroes eq. 6). With no pedestrian in stages 1-3 the
# proxemic term is zero anyway, so it continues from the Active Vision run's state at the end of
# stage 3 (obstacles):
#   avsn-train curriculum --config configs/curriculum_no_social_nav.yaml \
#       --start-from ../data/runs/av/branches/2_obstacles --logdir ../data/runs/no_social_nav
# Its stages and caps are Active Vision's from ped1 on (tests/test_ablations.py). Should the
# branch folder be lost, --init-weights with that run's obstacles milestone policy starts it
# from the weights instead (empty replay, fresh optimizer).
train_preset: avsn
env_modules: [avsn.envs]
env_kwargs: {camera: fast, detector: sim, depth: sim, heat: attention, mode: train, social_reward: false}
stages:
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
