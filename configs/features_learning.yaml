# The learning benchmark's features (configs/learning.yaml): the `learning` clips through its saliency network's
# encoder, with the generator's ground-truth boxes, so the feature anticipators see the same clips, steps and
# network as DRIVE's rows.
#   drive-features --config-name features_learning
defaults:
  - features
  - override data: synthetic_learning
  - _self_

out: data/features/learning

saliency:
  checkpoint: outputs/learning/saliency/checkpoints/best.pt
