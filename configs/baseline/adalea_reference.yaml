# @package _global_
# AdaLEA's adaptive loss on DSA-RNN's reference network and schedule (dsa_reference): AdaLEA has no public code,
# so only the network and schedule are the reference's; the shift is adalea_gamma x the previous epoch's
# validation mTTA of train.protocol (docs/baselines.md).
baseline:
  name: adalea
  reference: true
  embed_dim: 256
  hidden_dim: 512
  att_dim: 256
  dropout: 0.5
  adalea_gamma: 1.0
  adalea_metric: mtta
train:
  epochs: 30
  batch_clips: 10
  lr: 1.0e-4
  grad_clip: 0.0
  scheduler: none
  drop_last: false
