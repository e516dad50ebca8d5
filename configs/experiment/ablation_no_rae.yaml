# @package _global_
# Paper ablation row: SAC without the RAE encoder (on the configured data). The paper's fixation supervision
# I[t > t_a], as every paper row (see drive.yaml).
defaults:
  - override /agent: sac_mlp
env:
  fixation_supervision: paper
