# tiny: for tests. A handful of short, small clips; a few seconds to generate.
name: tiny
formats: [dada_small, dad, dada2000]
scene:
  size: [48, 112]
  observers: 3
dada_small:
  fps: 10
  clip_frames: 30
  aug_crops: 1
  aug_shift: 3
  splits:
    training: {positives: 3, negatives: 3}
    validation: {positives: 1, negatives: 1}
    testing: {positives: 2, negatives: 2}
dad:
  splits:
    training: {positives: 2, negatives: 2}
    testing: {positives: 1, negatives: 1}
