# The saliency network of the learning benchmark (configs/learning.yaml), pretrained on the `learning` training maps.
#   drive-train-saliency --config-name learning_saliency
defaults:
  - saliency
  - override data: synthetic_learning
  - _self_

epochs: 6   # validation CC 0.727 after one epoch, 0.775 after two (about 25 s each at two threads)

hydra:
  run:
    dir: ${drive.rank_dir:outputs/learning/saliency}
