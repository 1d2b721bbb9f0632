# issue 17's throughput target, measured in the curriculum trainer itself: the avsn train preset,
# heat="attention" (the shipped model at 5 Hz in every worker), one pedestrian, train ratio 32
train_preset: avsn
env_modules: [avsn.envs]
env_kwargs: {camera: fast, detector: sim, depth: sim, heat: attention, mode: train}
train: {log_every: 500, replay_size: 20000}
stages:
  - name: ped1
    env: avsn/Inspection-v0
    env_kwargs: {num_pedestrians: 1}
    advance: {success: {attempts: 30, at_least: 0.6}}
    max_steps: 5000
