# drive-train-baseline: a feature anticipator (DSA-RNN, AdaLEA, UString, DSTA) on DAD/UString-layout features ->
# validation every epoch -> best checkpoint on validation -> one test -> results.{json,md}, test_scores.npz.
#   drive-features && drive-train-baseline baseline=ustring       # the synthetic `small` data, end to end
#   drive-train-baseline baseline=dsa train.epochs=30 seed=1
#   drive-train-baseline baseline=dsta baseline.fusion=score
#   drive-train-baseline -m baseline=dsa,adalea,ustring,dsta seed=0,1,2
#   drive-train-baseline baseline=dsta_reference     # DSTA as its code builds and trains it (docs/baselines.md)
defaults:
  - baseline_schema    # the structured schema (drive.training.anticipators.BaselineRunConfig)
  - _self_             # before the model: a *_reference preset sets the reference's training schedule too
  - baseline: ustring  # dsa | adalea | ustring | dsta, or dsa_reference | adalea_reference | ustring_reference | dsta_reference

seed: 0
device: auto
deterministic: true
resume: null           # a run folder to continue from its newest epoch checkpoint

data:
  root: data/features/synthetic_small   # what `drive-features` writes by default
  format: auto         # dad_features | ccd_features | a3d_features | auto
  train_split: training
  val_split: validation                 # null: hold out data.val_from_train of training (DAD and CCD have none)
  test_split: testing
  val_from_train: 0.1
  frame_size: [720, 1280]               # (H, W) of the boxes when a file does not record it (DAD, CCD, A3D)

train:
  epochs: 20
  batch_clips: 10
  lr: 1.0e-3
  grad_clip: 10.0
  scheduler: none      # none | plateau (ReduceLROnPlateau on train.plateau_on at the epoch's last batch)
  plateau_factor: 0.5
  plateau_patience: 5
  plateau_on: loss
  drop_last: false
  protocol: corrected
  select_metric: auc_video
  keep_checkpoints: 2

hydra:
  callbacks:   # a sweep whose jobs are all refused leaves the sweep folder's multirun.yaml as it was
    sweep_record:
      _target_: drive.cli._hydra.SweepRecord
  run:
    dir: ${drive.run_dir:${resume},outputs/baseline/${now:%Y-%m-%d_%H-%M-%S},baseline}
  output_subdir: ${drive.hydra_subdir:${resume},${now:%Y-%m-%d_%H-%M-%S},baseline,${hydra.runtime.output_dir}}
  job_logging:   # in the run folder only for the launch that holds it
    handlers:
      file:
        filename: ${drive.rank_log:${drive.job_log:${hydra.runtime.output_dir}/${hydra.job.name}.log,${resume},baseline}}
  sweep:
    dir: ${drive.fresh_dir:multirun/baseline/${now:%Y-%m-%d_%H-%M-%S}}
    subdir: ${hydra.job.num}
  job:
    chdir: false
