# @package _global_
# cfgs/sac_ae_mlnet_sl.yml: the supervised-only ablation (pure_sl), dynamic fusion.
defaults:
  - override /data: dada_small
  - override /saliency: mlnet
  - override /agent: sl
env:
  fusion: dynamic
train:
  env_batch: 5
