# The comparison table: the four feature anticipators on the learning benchmark's clips (the bench data's
# features: the bench saliency network's encoder, ground-truth boxes, 48 steps at 6 steps/s), 3 seeds each,
# selected on validation and tested once on the same 300 test clips as DRIVE's rows.
#   drive-features --config-name features_bench                        # 1. the features (about 10 min)
#   drive-train-baseline --config-name baseline_bench -m                # 2. the sweep, 12 runs
#   drive-report multirun/baseline_bench/STAMP DRIVE=outputs/bench/diag/drive_u1b256 --protocols corrected,ustring2020,drive2021
defaults:
  - baseline
  - _self_

data:
  root: data/features/bench

train:
  epochs: 5      # 0.5-1.5 min an epoch at one thread (2-3 with two runs side by side): 12 runs in about an hour

hydra:
  sweep:
    dir: ${drive.fresh_dir:multirun/baseline_bench/${now:%Y-%m-%d_%H-%M-%S}}
    subdir: ${hydra.job.override_dirname}
  sweeper:
    params:   # seed outermost: every model gets its first seed before any gets its second
      seed: 0,1,2
      baseline: dsa,adalea,ustring,dsta
