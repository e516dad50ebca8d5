# @package _global_
# The reference's behaviour where it differs from the paper: detached SAC actor loss (B2), negatives never
# rewarded and a strict threshold (B6), reported under the drive2021 protocol. For reproducing published numbers.
defaults:
  - override /env: reference
agent:
  actor_rl_gradient: false
train:
  protocol: drive2021
