# No logger: results.json, results.md and checkpoints only.
tensorboard: false
