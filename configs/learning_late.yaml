# The visual-explanation benchmark's second preset: everything as configs/learning.yaml (the agents, 2 epochs, the
# selection on validation) on the `learning_late` data (configs/synth/learning_late.yaml: the accident 55-95 % into
# its clip, the hazard on its collision course 2-3.5 s before it, 600 test clips), with its own saliency network.
# Choices made on `learning` (a fixation reward, a fixation source) are checked here, where they were not made
# (docs/benchmarks.md, "Where the agent looks"). Two runs side by side, one torch thread each:
#   drive-synth synth=learning_late workers=2
#   drive-train-saliency --config-name learning_late_saliency
#   OMP_NUM_THREADS=1 drive-train --config-name learning_late -m    # DRIVE, SL and DRIVE+ with dense fixation supervision
#   OMP_NUM_THREADS=1 drive-train --config-name learning_late -m experiment=drive_plus env.fixation_source=policy,human,hazard_oracle,road_ahead,random_walk
defaults:
  - learning
  - override data: synthetic_learning_late
  - _self_

saliency:
  checkpoint: outputs/learning_late/saliency/checkpoints/best.pt

hydra:
  sweep:
    dir: multirun/learning_late/explanation
    subdir: ${hydra.job.override_dirname}
  sweeper:
    params:
      seed: 7,8,9
      experiment: drive,ablation_sl,drive_plus_dense
