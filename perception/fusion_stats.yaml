# Per-channel statistics of the fused image (avsn.perception.fusion); made by the command below.
mean:
- -0.096011
- 0.112118
- -0.028646
std:
- 0.414129
- 0.197629
- 0.77115
frames: 4500
command: python -m avsn.envs.fusion_stats --heat attention
made_utc: '2026-12-13T16:46:33Z'
notes: raw channels (gray [-1,1] with boxes -1, edges [0,1] with borders, depth [-1,1])
  after the bilinear resize to 96 px; fast camera path, sim detector and depth, heat
  attention, random actions
