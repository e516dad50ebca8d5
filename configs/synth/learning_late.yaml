# learning_late: the `learning` preset (configs/synth/learning.yaml) with the accident later in its clip and the
# hazard turning earlier, the preset on which the visual-explanation benchmark checks choices made on `learning`
# (docs/benchmarks.md, "Where the agent looks"). 5 s clips at 30 fps (30 steps at 6 steps/s), 64x152 pixels; the
# accident 55-95 % into the clip (2.75-4.75 s in, against 30-90 %), the hazard on its collision course 2-3.5 s
# before it (at most 0.8 x the accident time; against 1-3 s). 200 training, 60 validation and 600 test clips (half
# positive each): one run's video-AUC interval about +-0.03 at these AUCs.
#   drive-synth synth=learning_late workers=2
name: learning_late
seed: 1   # scenes drawn apart from `learning`'s (seed 0)
formats: [dada_small]
scene:
  size: [64, 152]
  hazard_lead_time: [2.0, 3.5]
  toa_position: [0.55, 0.95]
dada_small:
  fps: 30
  clip_frames: 150
  aug_crops: 0
  aug_shift: 10
  splits:
    training: {positives: 100, negatives: 100}
    validation: {positives: 30, negatives: 30}
    testing: {positives: 300, negatives: 300}
