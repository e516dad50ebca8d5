# @package _global_
# cfgs/reinforce_mlnet.yml: REINFORCE with a value baseline (done correctly, see drive.agent.reinforce).
defaults:
  - override /data: dada_small
  - override /saliency: mlnet
  - override /agent: reinforce
env:
  fusion: dynamic
train:
  env_batch: 5
