# The learning benchmark, sized to decide on a 2-core CPU: DRIVE (the paper), its switches one at a time, their
# best combination (drive_plus), SL and the paper's ablations on the `learning` preset (200 training, 60
# validation and 400 test clips of 5 s at 64x152, the accident 30-90 % into the clip), scored under `corrected`
# with matched negative windows. Every run reads the same pretrained saliency network, so rows differ only in the
# agent and the fusion.
#   drive-train-saliency --config-name learning_saliency                 # 1. the shared saliency network
#   OMP_NUM_THREADS=1 drive-train --config-name learning -m hydra/launcher=local_parallel   # 2. the sweep
#   python scripts/make_results_table.py multirun/learning/<stamp>       # 3. docs/results.md
# The full-size `bench` preset (configs/bench.yaml) is the GPU path.
defaults:
  - train
  - override data: synthetic_learning
  - _self_

saliency:
  checkpoint: outputs/learning/saliency/checkpoints/best.pt

env:
  cache_memory_mb: 2048   # every training and validation clip's bottom-up maps stay in memory

train:
  epochs: 2   # one epoch (6,000 transitions, 5,744 updates) plus validation: about 90 s per run, two runs side by side
  eval_batch: 20

hydra:
  sweep:
    dir: multirun/learning/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.override_dirname}
  sweeper:
    params:   # seed outermost: every configuration gets its first seed before any gets its second
      seed: 0,1,2
      experiment: drive,drive_plus,ablation_sl,ablation_no_rae,ablation_detached_actor,ablation_no_fixation,ablation_static_fusion
