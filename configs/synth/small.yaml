# small: the README demo. DADA-2000-small-like 5 s clips at 30 fps (150 frames), 120x288.
name: small
formats: [dada_small, dad]
scene:
  size: [120, 288]
dada_small:
  fps: 30
  clip_frames: 150
  aug_crops: 1
  aug_shift: 10
  splits:
    training: {positives: 8, negatives: 8}
    validation: {positives: 3, negatives: 3}
    testing: {positives: 4, negatives: 4}
dad:
  splits:
    training: {positives: 6, negatives: 6}
    testing: {positives: 3, negatives: 3}
