# tiny_features: for tests of the feature layouts. CCD (50 frames at 10 fps: videos, Crash-1500.txt, lists,
# vgg16_features) and UString's processed A3D (100 frames at 20 fps: features, detection pickles, frame labels),
# 4 + 2 clips each at the tiny frame size (2 + 2 training clips: the baselines' validation hold-out, one clip of
# each class, leaves one of each to train on, so docs/baselines.md's CCD and A3D commands run on it); about
# three seconds to generate:
#   drive-synth synth=tiny_features out=/tmp/tiny_features
name: tiny_features
formats: [ccd, a3d]
feature_dim: 32
scene:
  size: [48, 112]
  observers: 1
ccd:
  splits:
    training: {positives: 2, negatives: 2}
    testing: {positives: 1, negatives: 1}
a3d:
  splits:
    training: {positives: 2, negatives: 2}
    testing: {positives: 1, negatives: 1}
