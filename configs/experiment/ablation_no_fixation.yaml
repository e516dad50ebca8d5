# @package _global_
# Paper ablation row: no fixation supervision and no fixation reward.
defaults:
  - override /agent: no_fixation
env:
  fixation_reward: false
