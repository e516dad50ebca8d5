# @package _global_
# Paper ablation row: bottom-up attention only (no foveated top-down pass). The paper's fixation supervision
# I[t > t_a], as every paper row (see drive.yaml).
env:
  fusion: bottom_up
  fixation_supervision: paper
