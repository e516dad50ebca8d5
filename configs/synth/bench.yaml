# bench: learning benchmarks. A few hundred clips with a held-out test split.
name: bench
formats: [dada_small, dad]
scene:
  size: [120, 288]
dada_small:
  fps: 30
  clip_frames: 150
  aug_crops: 1
  aug_shift: 10
  splits:
    training: {positives: 120, negatives: 120}
    validation: {positives: 25, negatives: 25}
    testing: {positives: 50, negatives: 50}
dad:
  splits:
    training: {positives: 40, negatives: 40}
    testing: {positives: 20, negatives: 20}
