# Stable-Baselines3's PPO on the continuous [score, x, y] (on-policy: n_steps transitions per update). Needs pip
# install -e ".[baselines]"; schema: drive.training.algo.SB3Config. The `agent` group is not used.
#   drive-train algo=ppo algo.sb3.frame_stack=4
name: ppo
sb3:
  frame_stack: 1         # k > 1: the last k states, concatenated (SB3's policies have no recurrent head)
  net_arch: [64, 64]
  learning_rate: 3.0e-4
  batch_size: 64
  gamma: 0.99
  learning_starts: 256   # off-policy learners: random transitions first
  buffer_size: 100000
  n_steps: 256           # PPO: transitions per rollout
  score_bins: 5          # DQN: score levels of the action grid
  grid: [3, 3]           # DQN: fixations (columns, rows)
