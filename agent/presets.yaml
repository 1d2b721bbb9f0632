# DreamerV3 size presets as data (reference configs.yaml, 2024 revision: size1m ... size400m).
# Each preset overrides the defaults of avsn.agent.dreamer_config.DreamerConfig; the reference
# regex `.*\.units` applies to encoder, decoder and every head, `.*\.depth` to encoder and decoder.
size1m:
  rssm: {deter: 512, hidden: 64, classes: 4}
  enc: {depth: 4, units: 64}
  dec: {depth: 4, units: 64}
  heads: {units: 64}
size12m:
  rssm: {deter: 2048, hidden: 256, classes: 16}
  enc: {depth: 16, units: 256}
  dec: {depth: 16, units: 256}
  heads: {units: 256}
size25m:
  rssm: {deter: 3072, hidden: 384, classes: 24}
  enc: {depth: 24, units: 384}
  dec: {depth: 24, units: 384}
  heads: {units: 384}
size50m:
  rssm: {deter: 4096, hidden: 512, classes: 32}
  enc: {depth: 32, units: 512}
  dec: {depth: 32, units: 512}
  heads: {units: 512}
size200m:
  rssm: {deter: 8192, hidden: 1024, classes: 64}
  enc: {depth: 64, units: 1024}
  dec: {depth: 64, units: 1024}
  heads: {units: 1024}
# Not a reference preset: the reference's `debug` sizes, for unit tests (seconds on a CPU).
tiny:
  rssm: {deter: 16, hidden: 8, stoch: 4, classes: 4, blocks: 4}
  enc: {depth: 2, units: 16, layers: 1}
  dec: {depth: 2, units: 16, layers: 1}
  heads: {units: 16, bins: 31, policy_layers: 1, value_layers: 1}
  batch_size: 4
  batch_length: 8
  imag_length: 5
# The AVSN agent (docs/agent.md, "The AVSN training preset"): the size1m model with the 2023
# paper's strided CNN in channels_last memory and the world model's training functions compiled:
# the reference CNN at full 96 x 96 resolution costs ~10x more on a CPU for the same stages.
# Learning rate 1e-4 for world model, actor and critic, the rate every learning evidence run used
# (CartPole on 2 seeds, the pixel grid), rather than the 2024 code's 4e-5: a CPU affords ~20k
# updates in the curriculum's 16 h, where the reference's 4e-5 is set for 10^5-10^6; at 4e-5 a
# first run's world model had not yet learned, after 1.2k updates, that the action changes the
# reward (docs/results/curriculum_av). (Until 2026-12-15 17:20 actor and critic ran at the 2023
# paper's 3e-5: 3.3x slower than in any evidence run.)
avsn:
  rssm: {deter: 512, hidden: 64, classes: 4}
  enc: {depth: 4, units: 64, cnn: stride, channels_last: true}
  # an MLP per vector key in the decoder: with one shared MLP the all-zero heat vector of the first
  # stages flattened its output and nothing else was decoded (docs/agent.md)
  dec: {depth: 4, units: 64, cnn: stride, channels_last: true, vector_trunk: per_key}
  heads: {units: 64}
  # the reward head at its own 1e-3 (docs/agent.md, "When the learning does not come")
  opt: {lr: 1.0e-4, ac_lr: 1.0e-4, reward_lr: 1.0e-3, warmup: 200}
  # the CPU-budget schedule every learning evidence run of docs/agent/README.md used (CartPole on
  # 2 seeds, the pixel grid): half the reference's sequence length and imagination from the last 8
  # posterior states of each sequence; 1.1 s per update here instead of 2.5 s (docs/agent.md)
  batch_length: 32
  imag_last: 8
  # imitate a curriculum guide's replayed actions beside learning in imagination (docs/agent.md,
  # "Attempt 5"); without a guide no step is guided and the term is zero
  loss_scales: {bc: 1.0}
  # ... and let that term shape the posterior: detached, the actor's imitation stalled at 55 % of
  # the guide's choices, where a small MLP on the raw goal vector reaches 70 % (docs/agent.md)
  bc_to_world_model: true
  compile: true
