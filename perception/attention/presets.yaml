# Attention-model size presets as data (paper 3.2). Each preset overrides the defaults of
# avsn.perception.attention.net.NetConfig. Geometry: a stem conv of stride `stem_stride`, then one
# stride-2 stage per further entry of `enc_channels`; the last stage is the bottleneck (R x R tokens
# per frame) and the skip maps are taken at R and 2R. `dec_channels` has one entry per decoder
# resolution from R up to the last transposed convolution that reaches the frame size.
#
# paper: the network as written: 320 -> 160 -> 80 (skip) -> 40 (skip, bottleneck), T*40*40 = 8000
#        tokens; on this machine's CPU it is a GPU model (see docs/attention.md for its cost).
paper:
  stem_stride: 2
  stem_kernel: 3
  enc_channels: [32, 64, 128]
  mask_channels: [16, 32, 64]
  enc_depth: 1
  dim: 128
  heads: 8
  dropout: 0.1
  skip_channels: 64
  dec_channels: [128, 64, 32, 16]
# cpu: the same structure with a 20x20 bottleneck for real-time inference on one CPU core:
#      patchify stem 320 -> 80, then 40 (skip) -> 20 (skip, bottleneck), T*20*20 = 2000 tokens.
cpu:
  stem_stride: 4
  stem_kernel: 4
  enc_channels: [16, 24, 48]
  mask_channels: [8, 12, 24]
  enc_depth: 1
  dim: 64
  heads: 8
  dropout: 0.1
  skip_channels: 24
  dec_channels: [48, 32, 16, 12, 8]
# tiny: not a real model; for unit tests (overfitting a tiny batch in seconds): 10x10 bottleneck.
tiny:
  stem_stride: 4
  stem_kernel: 4
  enc_channels: [8, 8, 8, 16]
  mask_channels: [4, 4, 4, 8]
  enc_depth: 0
  dim: 16
  heads: 8
  dropout: 0.0
  skip_channels: 8
  dec_channels: [16, 8, 8, 8, 8, 4]
