# The YOLO+Depth ablation (paper 4, Table 1): detector and depth, no attention heat (the heat vector
# and the heat in channel 1 are zero throughout). Before pedestrians appear this is the Active
# Vision run itself (its stages 1-3 already train with heat off), so it continues from that run's
# state at the end of stage 3 (obstacles):
#   avsn-train curriculum --config configs/curriculum_yolo_depth.yaml \
#       --start-from ../data/runs/av/branches/2_obstacles --logdir ../data/runs/yolo_depth
# Without --start-from it trains these stages from scratch (not the paper's experiment).
# With no attention model an environment step costs 4-6 ms of CPU (Inspection with 0 and 3
# pedestrians, Island, Construction; measured 2026-12-15), so the
# four workers take about 0.15 of a core at the run's rate and the learner gets both cores in every
# stage (learner_threads: 2; docs/agent.md).
# Its stages and caps are Active Vision's from ped1 on (tests/test_ablations.py). Should the
# branch folder be lost, --init-weights with that run's obstacles milestone policy starts it
# from the weights instead (empty replay, fresh optimizer).
train_preset: avsn
env_modules: [avsn.envs]
env_kwargs: {camera: fast, detector: sim, depth: sim, heat: none, mode: train}
stages:
  - name: ped1
    env: avsn/Inspection-v0
    env_kwargs: {num_pedestrians: 1}
    advance:
      success: {attempts: 30, at_least: 0.6}
      plateau: {window_steps: 5000, min_gain: 0.002, min_steps: 10000}
    max_steps: 15000
    learner_threads: 2
    guide: {policy: goal_seek_scan, envs: 1}
  - name: ped2
    env: avsn/Inspection-v0
    env_kwargs: {num_pedestrians: 2}
    advance:
      success: {attempts: 30, at_least: 0.6}
      plateau: {window_steps: 5000, min_gain: 0.002, min_steps: 10000}
    max_steps: 15000
    learner_threads: 2
    guide: {policy: goal_seek_scan, envs: 1}
  - name: ped3
    env: avsn/Inspection-v0
    env_kwargs: {num_pedestrians: 3}
    advance:
      plateau: {window_steps: 5000, min_gain: 0.002, min_steps: 10000}
    max_steps: 15000
    learner_threads: 2
    guide: {policy: goal_seek_scan, envs: 1}
  - name: island
    env: avsn/Island-v0
    advance:
      plateau: {window_steps: 5000, min_gain: 0.002, min_steps: 10000}
    max_steps: 15000
    learner_threads: 2
    guide: {policy: goal_seek_scan, envs: 1}
  - name: construction
    env: avsn/Construction-v0
    advance:
      plateau: {window_steps: 5000, min_gain: 0.002, min_steps: 10000}
    max_steps: 15000
    learner_threads: 2
    guide: {policy: goal_seek_scan, envs: 1}
