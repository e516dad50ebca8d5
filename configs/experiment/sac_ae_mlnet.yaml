# @package _global_
# The reference's default config (cfgs/sac_ae_mlnet.yml): MLNet on 480x640 letterboxed DADA-2000-small, SAC
# with the RAE encoder, static fusion rho 0.97, env batch 5, data_aug. Point saliency.checkpoint (or
# saliency.vgg16_weights) at weights you have; nothing is downloaded.
defaults:
  - override /data: dada_small
  - override /saliency: mlnet
  - override /agent: sac_rae
  - override /env: default
env:
  fusion: static
  rho: 0.97
train:
  env_batch: 5
