# @package _global_
# DRIVE (experiment=drive) with one switch beyond the paper (docs/agent.md, the learning benchmark's rows).
defaults:
  - override /agent: sac_rae
env:
  fusion: dynamic
  fixation_supervision: paper
agent:
  sequence_length: 8   # updates on runs of 8 consecutive steps (64 / 8 = 8 runs), BPTT through the accident cell
  burn_in: 8           # after 8 steps replayed without gradient from the stored state (R2D2's burn-in)
