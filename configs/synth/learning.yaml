# learning: the learning benchmark sized for a 2-core CPU (configs/learning.yaml). 5 s clips at 30 fps (150
# frames, 30 steps at 6 steps/s) at 64x152 pixels (multiples of 8, as the saliency networks need), the accident anywhere from 30 % to 90 % of the clip (1.5-4.5 s
# in), so neither the clip's start nor its end is a fixed offset from the accident, and the hazard turning onto
# its collision course 1-3 s before it (at most 0.8 x the accident time). 200 training clips, 60 validation and
# 400 test clips (half positive each): enough test clips that a row's video AUC interval is about +-0.03.
#   drive-synth synth=learning workers=2
name: learning
formats: [dada_small]
scene:
  size: [64, 152]
  hazard_lead_time: [1.0, 3.0]
  toa_position: [0.3, 0.9]
dada_small:
  fps: 30
  clip_frames: 150
  aug_crops: 0
  aug_shift: 10
  splits:
    training: {positives: 100, negatives: 100}
    validation: {positives: 30, negatives: 30}
    testing: {positives: 200, negatives: 200}
