# DRIVE without fixation supervision (e.g. for DAD, which has no fixations). Pair with env.fixation_reward=false.
defaults:
  - sac_rae
  - _self_
use_fixation: false
