# The saliency network of the learning benchmark (see bench.yaml), pretrained on the `bench` training maps.
#   drive-train-saliency --config-name bench_saliency
defaults:
  - saliency
  - override data: synthetic_bench
  - _self_

hydra:
  run:
    dir: outputs/bench/saliency
