# @package _global_
# Paper ablation row: no fixation supervision and no fixation reward. fixation_supervision: paper as every paper
# row (see drive.yaml); with no fixation loss or reward it only narrows the reported gt_fixation_mask.
defaults:
  - override /agent: no_fixation
env:
  fixation_reward: false
  fixation_supervision: paper
