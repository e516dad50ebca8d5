# @package _global_
# Paper ablation row "SL" (SAC x, RAE v, fixations v): DRIVE's RAE encoder kept, the critic and the temperature
# removed (agent=sl, the reference's pure_sl), so the row differs from DRIVE in the RL alone. Its log-std heads
# never learn, so collect: auto collects deterministically, as it is evaluated. The paper's fixation supervision
# I[t > t_a], as every paper row (see drive.yaml). Encoder-free SL: agent=sl_mlp.
defaults:
  - override /agent: sl
env:
  fixation_supervision: paper
