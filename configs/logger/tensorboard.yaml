# TensorBoard event files in <run>/tb (scalars with the keys listed in docs/training.md).
tensorboard: true
