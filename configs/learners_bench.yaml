# The other learners on the learning benchmark beside DRIVE's agent: tabular Q-learning and SARSA, and
# Stable-Baselines3's DQN, PPO, TD3 and SAC, 3 seeds each, on the bench data, its saliency network and its 300
# test clips, each selected on validation and tested once.
#   OMP_NUM_THREADS=1 drive-train --config-name learners_bench -m     # the sweep, 21 runs, one at a time
#   drive-report multirun/learners_bench/STAMP DRIVE=outputs/bench/diag/drive_u1b256 --spread
# The budget is the same for every learner: one epoch over 500 of the 1,000 training clips (evenly spaced, so
# half accidents), 24,000 transitions, validated on 50 clips. A run of one epoch over all the clips took 17
# minutes here with another beside it (18 runs: about 2.5 hours on the 2 cores); at this budget, 6-8 minutes.
# DRIVE's row (algo=sac_drive) has the same budget; the first section of docs/results_bench.md has longer DRIVE runs.
defaults:
  - train
  - override data: synthetic_bench
  - _self_

saliency:
  checkpoint: outputs/bench/saliency/checkpoints/best.pt

env:   # one epoch reads each training clip once, so an in-memory cache would only hold memory; the runs share
  cache_memory_mb: 0            # the on-disk one instead: the first run writes each clip's bottom-up maps
  cache_dir: data/cache/bench   # (about 10 GB) and every later run reads them

agent:   # DRIVE's row: the benchmark's one update of 256 per batched step (the other learners ignore `agent`)
  updates_per_step: 1
  batch_size: 256

train:
  epochs: 1
  max_train_clips: 500
  max_val_clips: 50     # one epoch: validation has one checkpoint to choose, so it only has to show it runs
  eval_batch: 16        # 16 validation and test clips stepped together (8 by default): fewer, larger steps

hydra:
  sweep:
    dir: ${drive.fresh_dir:multirun/learners_bench/${now:%Y-%m-%d_%H-%M-%S}}
    subdir: ${hydra.job.override_dirname}
  sweeper:
    params:   # seed outermost: every learner gets its first seed before any gets its second
      seed: 0,1,2
      algo: sac_drive,q_learning,sarsa,dqn,ppo,td3,sac_sb3
