# @package _global_
# DRIVE+ : DRIVE (experiment=drive) with the switches the learning benchmark found to help (docs/results.md):
# the critic's TD loss kept off the shared encoder and the accident score left to the anticipation loss, so
# RL trains the fixation (whose actions change what is seen) and the critic reads the latent the RAE shapes.
# Chosen as the DRIVE variant with the highest mean validation video AUC over two seeds (the same settings as
# experiment=drive_td_off_score_sl, whose runs count as its seeds 0 and 1 in the table).
defaults:
  - override /agent: sac_rae
env:
  fusion: dynamic
  fixation_supervision: paper
agent:
  critic_encoder_grad: 0.0   # the critic's TD loss kept off the shared encoder: the RAE alone trains it
  score_from_rl: false       # the score learnt by the anticipation loss alone; RL trains the fixation
