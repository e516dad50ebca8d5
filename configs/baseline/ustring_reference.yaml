# @package _global_
# UString as Cogito2012/UString @0ef5e9c builds and trains it (docs/baselines.md lists every point): h 256, z 256
# (main.py's default), the directed pixel-distance graph with its all-ones fallback, fresh weight draws at every
# step, 10 draws at test, the frame-index aggregation; Adam 5e-4 (run_train_test.sh) for 30 epochs, clipping 10,
# ReduceLROnPlateau(0.5, 5) on the last batch's log posterior, drop_last.
baseline:
  name: ustring
  reference: true
  hidden_dim: 256
  latent_dim: 256
  dropout: 0.5
  bayes_samples: 2
  kl_weight: 1.0e-3
  aux_weight: 10.0
  ranking_weight: 10.0
train:
  epochs: 30
  batch_clips: 10
  lr: 5.0e-4
  grad_clip: 10.0
  scheduler: plateau
  plateau_factor: 0.5
  plateau_patience: 5
  plateau_on: log_posterior
  drop_last: true
