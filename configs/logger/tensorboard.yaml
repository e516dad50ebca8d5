# TensorBoard event files in <run>/tb (scalars with the keys listed in the README).
tensorboard: true
