# The saliency network of the learning benchmark (see bench.yaml), pretrained on the `bench` training maps.
#   drive-train-saliency --config-name bench_saliency
defaults:
  - saliency
  - override data: synthetic_bench
  - _self_

epochs: 2   # validation CC 0.835 after one epoch, 0.857 after two (about 10 minutes each at one thread)

hydra:
  run:
    dir: ${drive.rank_dir:outputs/bench/saliency}
