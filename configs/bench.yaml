# The full-size learning benchmark (the GPU path; the 2-core one is configs/learning.yaml): DRIVE and its ablations on the synthetic `bench` preset, 3 seeds each, as one sweep.
#   drive-train-saliency --config-name bench_saliency          # 1. the saliency network all runs share
#   drive-train --config-name bench -m hydra/launcher=local_parallel   # 2. the sweep, two runs at a time
#   drive-report multirun/bench/<stamp> --bounds --out outputs/bench/results.md   # 3. its report
# Every run reads the same pretrained saliency network, so the rows differ only in the agent and the fusion.
# The rows are the paper's as it defines them: its sparse fixation supervision I[t > t_a] (each preset sets
# env.fixation_supervision: paper), the clip end terminal (agent.clip_end default) and agent.collect: auto
# (sampled for SAC with its actor gradient, deterministic for SL, deterministic plus noise for the detached actor).
defaults:
  - train
  - override data: synthetic_bench
  - _self_

saliency:
  checkpoint: outputs/bench/saliency/checkpoints/best.pt

env:
  cache_memory_mb: 8192   # every training and validation clip's bottom-up maps: 1,150 clips x 48 steps x ~140 KB

agent:   # one update of 256 per batched step of 4 clips instead of DRIVE's 4 of 64: the same transitions sampled
  updates_per_step: 1   # per env step, a quarter of the updates; 1.34x faster per epoch here, and its validation
  batch_size: 256       # AUC after two epochs was 0.62 against 0.45 (one seed each; docs/results_bench.md)

train:
  epochs: 3

hydra:
  sweep:
    dir: ${drive.fresh_dir:multirun/bench/${now:%Y-%m-%d_%H-%M-%S}}
  sweeper:
    params:   # seed outermost: every configuration gets its first seed before any gets its second
      seed: 0,1,2
      experiment: drive,ablation_no_rae,ablation_sl,ablation_detached_actor,ablation_no_fixation,ablation_static_fusion
