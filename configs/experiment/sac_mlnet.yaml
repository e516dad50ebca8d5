# @package _global_
# cfgs/sac_mlnet.yml: SAC without the RAE (the heads read the max/avg halves), dynamic fusion rho 0.5.
defaults:
  - override /data: dada_small
  - override /saliency: mlnet
  - override /agent: sac_mlp
env:
  fusion: dynamic
  fusion_margin: 0.5
train:
  env_batch: 5
