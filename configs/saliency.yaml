# drive-train-saliency: pretrain a saliency network on a dataset's attention maps.
#   drive-train-saliency                                   # light model on the synthetic `small` data
#   drive-train-saliency data=dada_small saliency=mlnet saliency.vgg16_weights=/path/vgg16.pth
#   drive-train-saliency resume=outputs/saliency/<time>                # continue an interrupted run
#   torchrun --nproc-per-node 4 -m drive.cli.train_saliency epochs=6    # 4 processes (DDP), one clip each per step
defaults:
  - saliency_schema   # the structured schema (drive.pretraining.saliency.SaliencyTrainConfig)
  - data: synthetic_small
  - saliency: light
  - _self_

seed: 0
device: auto            # auto | cpu | cuda[:N]
deterministic: false
epochs: 6
batch_frames: 16        # frames of one clip per optimisation step
lr: 1.0e-3
weight_decay: 1.0e-4
loss: kld_cc            # kld_cc | mlnet
prior_divisor: cells    # mlnet loss: cells (intended) | reference (B14)
max_train_clips: null
max_val_clips: null
num_workers: 0          # DataLoader workers decoding clips (raise on machines with spare cores)
keep_checkpoints: 3
clips_per_step: null    # clips per optimisation step (null: one per process; torchrun needs a multiple of them)
accumulate_clips: false # one forward and backward per clip's minibatch, gradients added (one minibatch's memory)
resume: null            # a run folder to continue (its saved config is used)
autocast_bf16: false    # bfloat16 autocast of the forward passes (CUDA only)
compile: false          # torch.compile the network (eager, with a warning, if it fails)

hydra:
  callbacks:   # a sweep whose jobs are all refused leaves the sweep folder's multirun.yaml as it was
    sweep_record:
      _target_: drive.cli._hydra.SweepRecord
  run:   # a resumed run logs into RUN_DIR (Hydra's record to RUN_DIR/.hydra/resume_<time>); under torchrun only rank 0 writes here
    dir: ${drive.rank_dir:${drive.run_dir:${resume},outputs/saliency/${now:%Y-%m-%d_%H-%M-%S},saliency}}
  output_subdir: ${drive.rank_subdir:${drive.hydra_subdir:${resume},${now:%Y-%m-%d_%H-%M-%S},saliency,${hydra.runtime.output_dir}}}
  job_logging:
    handlers:
      file:
        filename: ${drive.rank_log:${drive.job_log:${hydra.runtime.output_dir}/${hydra.job.name}.log,${resume},saliency}}
  sweep:
    dir: ${drive.fresh_dir:multirun/saliency/${now:%Y-%m-%d_%H-%M-%S}}
    subdir: ${hydra.job.num}
  job:
    chdir: false
