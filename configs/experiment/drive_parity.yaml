# @package _global_
# DRIVE (experiment=drive) with one switch beyond the paper (docs/agent.md, the learning benchmark's rows).
defaults:
  - override /agent: sac_rae
env:
  fusion: dynamic
  fixation_supervision: paper
agent:
  actor_update_interval: 1  # the heads (their supervised losses included) step on every update, as SL's
