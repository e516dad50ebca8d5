# @package _global_
# Paper ablation row: SAC without the RAE encoder (on the configured data).
defaults:
  - override /agent: sac_mlp
