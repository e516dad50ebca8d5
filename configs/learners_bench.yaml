# The other learners on the learning benchmark: tabular Q-learning and SARSA, and Stable-Baselines3's DQN, PPO,
# TD3 and SAC, 3 seeds each, on the bench data, its saliency network and its 300 test clips (DRIVE's rows read the
# same), each selected on validation and tested once.
#   drive-train --config-name learners_bench -m                          # the sweep, 18 runs, one at a time
#   python scripts/comparison_table.py --sweep multirun/learners_bench/STAMP DRIVE=outputs/bench/diag/drive_u1b256
# The budget is one epoch (one pass over the 1,000 training clips: 48,000 transitions) per run, for every learner
# alike; DRIVE's own row trained three (docs/results.md gives each row's env steps and minutes).
defaults:
  - train
  - override data: synthetic_bench
  - _self_

saliency:
  checkpoint: outputs/bench/saliency/checkpoints/best.pt

env:   # one epoch reads each training clip once, so an in-memory cache would only hold memory; the runs share
  cache_memory_mb: 0            # the on-disk one instead: the first run writes each clip's bottom-up maps
  cache_dir: data/cache/bench   # (about 10 GB) and every later run reads them

train:
  epochs: 1

hydra:
  sweep:
    dir: multirun/learners_bench/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.override_dirname}
  sweeper:
    params:   # seed outermost: every learner gets its first seed before any gets its second
      seed: 0,1,2
      algo: q_learning,sarsa,dqn,ppo,td3,sac_sb3
