# drive-train: saliency network (pretrained first unless saliency.checkpoint is set) -> RL training ->
# validation every epoch -> best checkpoint on validation -> one test evaluation -> results.{json,md}.
#   drive-train                                    # DRIVE's sac_rae on the synthetic `small` data
#   drive-train agent=sl train.epochs=5 seed=1
#   drive-train experiment=sac_ae_mlnet saliency.checkpoint=/path/mlnet.pt
#   drive-train -m seed=0,1,2 agent=sac_rae,sl          # a sweep; then drive-report multirun/train/<time>
#   drive-train algo=q_learning                          # a tabular learner on the same episodes and metrics
defaults:
  - train_schema       # the structured schema (drive.training.env_learner.TrainConfig): every knob exists, typos are errors
  - algo: sac_drive     # sac_drive (DRIVE's agent: the `agent` group) | q_learning | sarsa | ppo | td3 | sac_sb3 | dqn
  - data: synthetic_small
  - saliency: light
  - env: default
  - agent: sac_rae
  - logger: tensorboard
  - _self_
  - experiment: null   # experiment/*.yaml presets override the groups above

seed: 0
device: auto
deterministic: true
resume: null           # a run folder to continue from its newest epoch checkpoint (drive-train resume=RUN_DIR)

pretrain:              # saliency pretraining when saliency.checkpoint is null
  epochs: 2
  max_clips: null
  loss: kld_cc

train:
  epochs: 3
  env_batch: 4
  start_steps: 256
  eval_batch: 8
  max_train_clips: null
  max_val_clips: null
  max_test_clips: null
  protocol: corrected
  select_metric: auc_video
  keep_checkpoints: 3
  checkpoint_every_updates: 0   # also snapshot the agent every N updates (0: epoch ends only)
  checkpoint_buffer: true   # keep the replay buffer in epoch checkpoints, for an exact resume

hydra:
  callbacks:   # a sweep whose jobs are all refused leaves the sweep folder's multirun.yaml as it was
    sweep_record:
      _target_: drive.cli._hydra.SweepRecord
  run:   # a resumed run (resume=RUN_DIR) logs into RUN_DIR; Hydra's record of it goes to RUN_DIR/.hydra/resume_<time>
    dir: ${drive.rank_dir:${drive.run_dir:${resume},outputs/train/${now:%Y-%m-%d_%H-%M-%S},agent}}
  output_subdir: ${drive.rank_subdir:${drive.hydra_subdir:${resume},${now:%Y-%m-%d_%H-%M-%S},agent,${hydra.runtime.output_dir}}}
  job_logging:   # under torchrun only rank 0 writes into the run folder
    handlers:
      file:
        filename: ${drive.rank_log:${drive.job_log:${hydra.runtime.output_dir}/${hydra.job.name}.log,${resume},agent}}
  sweep:
    dir: ${drive.fresh_dir:multirun/train/${now:%Y-%m-%d_%H-%M-%S}}
    subdir: ${hydra.job.num}   # runs are grouped by their overrides (.hydra/overrides.yaml), not by folder name
  job:
    chdir: false
