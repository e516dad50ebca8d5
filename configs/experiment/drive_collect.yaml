# @package _global_
# DRIVE (experiment=drive) with one switch beyond the paper (docs/agent.md, the learning benchmark's rows).
defaults:
  - override /agent: sac_rae
env:
  fusion: dynamic
  fixation_supervision: paper
agent:
  collect: noisy   # collect with tanh(mean) plus small noise: the replayed rho and foveation are near what evaluation visits
