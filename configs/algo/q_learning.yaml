# Tabular Q-learning on a k-means codebook of the state (cells) and a grid of discrete actions (score levels x
# fixations); schema: drive.agent.tabular.TabularConfig. The `agent` group is not used.
#   drive-train algo=q_learning algo.tabular.cells=64 train.epochs=5
name: q_learning
tabular:
  cells: 64
  fit_clips: 64
  score_bins: 5
  grid: [3, 3]
  lr: 0.1
  gamma: 0.99
  epsilon_start: 1.0
  epsilon_end: 0.05
  epsilon_decay_steps: 20000
