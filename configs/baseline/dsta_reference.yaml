# @package _global_
# DSTA as monjurulkarim/DSTA @8fc2ea3 builds and trains it (docs/baselines.md lists every point): h 512 (its
# temporal attention hard-codes 512 x 512), the untrained spatial attention, the per-step head's dropout on at
# test, the frame-index aggregation, auxiliary weight 15 (main.py's default); Adam 1e-4 (run_train_test.sh) for
# 30 epochs, clipping 10, ReduceLROnPlateau(0.5, 5) on the last batch's total loss, drop_last.
baseline:
  name: dsta
  reference: true
  hidden_dim: 512
  att_dim: 512
  dropout: 0.5
  temporal_window: 5
  aux_weight: 15.0
train:
  epochs: 30
  batch_clips: 10
  lr: 1.0e-4
  grad_clip: 10.0
  scheduler: plateau
  plateau_factor: 0.5
  plateau_patience: 5
  plateau_on: loss
  drop_last: true
