# @package _global_
# DRIVE with two switches beyond the paper (a candidate for the best combination, docs/results.md).
defaults:
  - override /agent: sac_rae
env:
  fusion: dynamic
  fixation_supervision: paper
agent:
  critic_encoder_grad: 0.0   # the critic's TD loss kept off the shared encoder: the RAE alone trains it
  score_from_rl: false       # the score learnt by the anticipation loss alone; RL trains the fixation
