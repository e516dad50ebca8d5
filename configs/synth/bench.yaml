# bench: learning benchmarks. 1,450 clips in the DADA-2000-small layout (1,000 training, 150 validation, 300
# test, half positive each): 8 s clips at 30 fps (240 frames), the accident 6.4-7.2 s in, and the hazard turning
# onto its collision course 2-5 s before it, so anticipation has room to be early. About 1.1 CPU-seconds and
# 0.8 MB per video: 27 CPU-minutes and 1.1 GB in all, about 14 minutes with two processes:
#   drive-synth synth=bench workers=2
name: bench
formats: [dada_small]
scene:
  size: [120, 288]
  hazard_lead_time: [2.0, 5.0]   # seconds before the accident; <= 0.8 x toa time (5.12 s here), so never clipped
  toa_position: [0.8, 0.9]       # of clip_frames: the accident at frames 192-216 (6.4-7.2 s)
dada_small:
  fps: 30
  clip_frames: 240
  aug_crops: 1
  aug_shift: 10
  splits:
    training: {positives: 500, negatives: 500}
    validation: {positives: 75, negatives: 75}
    testing: {positives: 150, negatives: 150}
