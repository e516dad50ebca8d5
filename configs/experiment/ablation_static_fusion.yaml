# @package _global_
# Paper ablation row: static attention fusion (rho 0.97) instead of dynamic attention fusion. The paper's
# fixation supervision I[t > t_a], as every paper row (see drive.yaml).
env:
  fusion: static
  rho: 0.97
  fixation_supervision: paper
