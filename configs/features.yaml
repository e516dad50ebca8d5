# drive-features: frame + per-object features (DAD/UString npz layout) of any dataset the package reads, for the
# feature anticipators (drive-train-baseline). Resumable; writes only into `out`.
#   drive-features                                           # synthetic `small` data, ground-truth boxes
#   drive-features saliency.checkpoint=outputs/saliency/RUN/checkpoints/best.pt out=data/features/mine
#   drive-features --config-name features_bench              # the learning benchmark's features
defaults:
  - features_schema    # the structured schema (drive.precompute.features.FeaturesConfig)
  - data: synthetic_small
  - saliency: light
  - _self_

out: data/features/synthetic_small
seed: 0
device: auto
deterministic: true

pretrain:              # a light network pretrained on the training maps when no backbone is given
  epochs: 2
  max_clips: null
  loss: kld_cc

boxes:
  source: synthetic    # synthetic (the generator's ground truth) | file (boxes.detections=DIR of <video_id>.npy)
  detections: null
  max_objects: 19
  min_score: 0.0

cells: 2               # RoI-align bins per box side
batch_frames: 32
dtype: float16

hydra:
  run:
    dir: outputs/features/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
