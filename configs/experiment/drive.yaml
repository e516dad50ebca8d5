# @package _global_
# The paper's DRIVE: SAC with the shared RAE encoder, dynamic attention fusion, anticipation and fixation
# supervision (the defaults of train.yaml, named so that a sweep can list it beside the ablations).
defaults:
  - override /agent: sac_rae
env:
  fusion: dynamic
