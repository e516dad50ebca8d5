# @package _global_
# Paper ablation row: bottom-up attention only (no foveated top-down pass).
env:
  fusion: bottom_up
