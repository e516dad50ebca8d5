# The learning benchmark's features: the bench data's clips through the bench saliency network's encoder, with
# the generator's ground-truth boxes, so the feature anticipators see the same clips, steps and network as DRIVE.
#   drive-features --config-name features_bench
defaults:
  - features
  - override data: synthetic_bench
  - _self_

out: data/features/bench
saliency:
  checkpoint: outputs/bench/saliency/checkpoints/best.pt
