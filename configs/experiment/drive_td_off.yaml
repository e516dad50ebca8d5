# @package _global_
# DRIVE (experiment=drive) with one switch beyond the paper (docs/agent.md, the learning benchmark's rows).
defaults:
  - override /agent: sac_rae
env:
  fusion: dynamic
  fixation_supervision: paper
agent:
  critic_encoder_grad: 0.0   # the critic's TD loss kept off the shared encoder: the RAE alone trains it, as in SL
