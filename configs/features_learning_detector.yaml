# The learning benchmark's features with imperfect boxes: as configs/features_learning.yaml (the `learning`
# clips through its saliency network's encoder), but the generator's ground-truth boxes pass through the
# simulated detector (drive/precompute/detector.py) first, so the feature anticipators can be compared on boxes
# like a real detector's against their rows on the perfect ones (data/features/learning).
#   drive-features --config-name features_learning_detector
#
# The rates are an assumption of what a decent off-the-shelf detector gives on dashcam footage; no measured
# error rates of detectors on dashcam data were at hand to copy (the field's feature files use Faster R-CNN or
# Cascade R-CNN boxes, top 19 per frame, without reporting their misses or false positives). The `learning`
# frames are 64x152 and half their road users are under 10 px high, so small boxes are missed more:
#   miss_rate 0.2, small_miss_rate 0.5 below 0.1 x the frame height  -> about 25% of the visible road users missed
#   false_positives 1.0 per step, scored in (0, 0.6]; real detections in (0.5, 1] (score_spread 0.5), so the
#     scores overlap a little and boxes.min_score=0.5 would remove 5 in 6 false positives and no real box
#   jitter 0.08: the centre off by 8% of the box's width / height (std), the size by about 8%
#   swap_rate 0.1 per step: at most 2.9 ID switches in a 30-step (5 s at 6 fps) clip, about 2 on the learning
#     clips (a step showing fewer than two detections has none)
defaults:
  - features
  - override data: synthetic_learning
  - _self_

out: data/features/learning_detector

saliency:
  checkpoint: outputs/learning/saliency/checkpoints/best.pt

boxes:
  source: simulated
  simulated:
    miss_rate: 0.2
    small_miss_rate: 0.5
    small_height: 0.1
    false_positives: 1.0
    false_positive_score: 0.6
    jitter: 0.08
    score_spread: 0.5
    swap_rate: 0.1
    seed: 0
