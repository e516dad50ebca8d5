# @package _global_
# DSA-RNN as smallcorgi/Anticipating-Accidents `accident.py` builds and trains it (docs/baselines.md lists every
# point): two linear embeddings (256) without activation, the softmax over all 19 slots masked afterwards, a
# 512-unit peephole LSTM with dropout on its output, N(0, 0.01) weights, the loss weighted from the clip's end;
# Adam 1e-4 for 30 epochs, batches of 10, no gradient clipping.
baseline:
  name: dsa
  reference: true
  embed_dim: 256
  hidden_dim: 512
  att_dim: 256
  dropout: 0.5
train:
  epochs: 30
  batch_clips: 10
  lr: 1.0e-4
  grad_clip: 0.0
  scheduler: none
  drop_last: false     # accident.py reads prebuilt batch files of exactly 10 clips
