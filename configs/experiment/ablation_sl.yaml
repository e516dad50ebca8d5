# @package _global_
# Paper ablation row: supervised anticipation and fixation losses only (no critic), on the configured data.
defaults:
  - override /agent: sl
