# Training presets as data: TrainConfig fields (agent/train_config.py), loaded by name
# (`avsn-train agent --train-preset NAME`, a curriculum's `train_preset:`). `preset` names the
# DreamerV3 model preset of presets.yaml. docs/agent.md ("The AVSN training preset") says why.
avsn:
  preset: avsn
  envs: 4
  vector: async          # environments step in 4 worker processes while the learner updates
  worker_threads: 1
  threads: 1             # the learner's core; the workers share the other
  train_ratio: 32
  replay_size: 200000    # 28.5 kB per AVSN step: 5.7 GB
  prefill: 2000
  log_every: 1000
  save_every_s: 300
# seconds on a CPU: for tests of the curriculum machinery
tiny:
  preset: tiny
  envs: 2
  vector: sync
  threads: 1
  train_ratio: 16
  replay_size: 4000
  prefill: 32
  log_every: 20
  save_every_s: 300
