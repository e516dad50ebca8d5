# @package _global_
# Paper ablation row: static attention fusion (rho 0.97) instead of dynamic attention fusion.
env:
  fusion: static
  rho: 0.97
