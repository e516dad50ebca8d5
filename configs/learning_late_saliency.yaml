# The saliency network of the `learning_late` preset (configs/learning_late.yaml), pretrained on its own training
# maps exactly as learning_saliency.yaml does on `learning`'s.
#   drive-train-saliency --config-name learning_late_saliency
defaults:
  - learning_saliency
  - override data: synthetic_learning_late
  - _self_

hydra:
  run:
    dir: ${drive.rank_dir:outputs/learning_late/saliency}
