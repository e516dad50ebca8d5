"""Training loops, checkpoints and logging: the only place that wires data, models, env, agent and logger."""
