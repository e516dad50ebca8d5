# drive-train-saliency: pretrain a saliency network on a dataset's attention maps.
#   drive-train-saliency                                   # light model on the synthetic `small` data
#   drive-train-saliency data=dada_small saliency=mlnet saliency.vgg16_weights=/path/vgg16.pth
defaults:
  - saliency_schema   # the structured schema (drive.training.saliency.SaliencyTrainConfig)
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

hydra:
  run:
    dir: outputs/saliency/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/saliency/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
