# @package _global_
# DRIVE (experiment=drive) with one switch beyond the paper (docs/agent.md, the learning benchmark's rows).
defaults:
  - override /agent: sac_rae
env:
  fusion: dynamic
  fixation_supervision: paper
agent:
  critic_privileged: true    # the critic also reads the label, the time to the accident and the time (training only)
