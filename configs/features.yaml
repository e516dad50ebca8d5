# drive-features: frame + per-object features (DAD/UString npz layout) of any dataset the package reads, for the
# feature anticipators (drive-train-baseline). Resumable; writes only into `out`.
#   drive-features                                           # synthetic `small` data, ground-truth boxes
#   drive-features saliency.checkpoint=outputs/saliency/RUN/checkpoints/best.pt out=data/features/mine
#   drive-features --config-name features_bench              # the learning benchmark's features
#   drive-features boxes.source=simulated boxes.simulated.miss_rate=0.25 out=data/features/missed  # imperfect boxes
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
  source: synthetic    # synthetic (the generator's ground truth) | simulated (that ground truth through the detector
                       # below) | file (boxes.detections=DIR of <video_id>.npy)
  detections: null
  max_objects: 19
  min_score: 0.0
  simulated:           # source=simulated only; rates per step of the clip, 0 = off (all 0: the ground truth exactly)
    miss_rate: 0.0     # probability that a visible road user is not detected in a step
    small_miss_rate: 0.0  # miss probability of a box lower than small_height x the frame height (the larger applies)
    small_height: 0.1  # "small" for small_miss_rate, a fraction of the frame height
    false_positives: 0.0  # mean false positives per step (Poisson); each copies a random real box's size and class
    false_positive_score: 0.5  # a false positive scores uniformly in (0, this]
    jitter: 0.0        # std of the box centre's noise as a fraction of its width / height (size: x exp(N(0, jitter^2)))
    score_spread: 0.0  # a real detection scores uniformly in (1 - this, 1]
    swap_rate: 0.0     # probability per step that two real detections exchange their slots from then on (ID switch)
    seed: 0            # with each clip's video id (SHA-256), seeds the clip's draws

cells: 2               # RoI-align bins per box side
batch_frames: 32
dtype: float16

hydra:
  run:
    dir: ${drive.fresh_dir:outputs/features/${now:%Y-%m-%d_%H-%M-%S}}   # a folder of its own, also for two launches in one second
  sweep:
    dir: ${drive.fresh_dir:multirun/features/${now:%Y-%m-%d_%H-%M-%S}}
    subdir: ${hydra.job.num}
  output_subdir: ${drive.hydra_subdir:null,${now:%Y-%m-%d_%H-%M-%S},features,${hydra.runtime.output_dir}}   # Hydra's record and log
  job_logging:   # only in a folder this launch may claim (absent or empty, not held by another process)
    handlers:
      file:
        filename: ${drive.rank_log:${drive.job_log:${hydra.runtime.output_dir}/${hydra.job.name}.log,null,features}}
  job:
    chdir: false
