# drive-cache build: the bottom-up maps and features of every clip, into the on-disk cache the env reads.
#   drive-cache build saliency.checkpoint=outputs/saliency/<time>/checkpoints/best.pt env.cache_dir=data/cache/small
#   drive-cache build -m shard=0,1,2,3 num_shards=4 hydra/launcher=local_parallel saliency.checkpoint=CKPT env.cache_dir=DIR
#   torchrun --nproc-per-node 4 -m drive.cli.cache build saliency.checkpoint=CKPT env.cache_dir=DIR   # 4 processes
defaults:
  - cache_schema   # the structured schema (drive.precompute.cache.CacheBuildConfig)
  - data: synthetic_small
  - saliency: light
  - env: default
  - _self_

splits: null       # null: the data group's training, validation and testing splits
shard: null        # shard=i num_shards=n: this job computes every n-th clip from the i-th
num_shards: null
device: auto

hydra:
  callbacks:   # a sweep whose jobs are all refused leaves the sweep folder's multirun.yaml as it was
    sweep_record:
      _target_: drive.cli._hydra.SweepRecord
  run:
    dir: ${drive.rank_dir:${drive.fresh_dir:outputs/cache/${now:%Y-%m-%d_%H-%M-%S}}}
  output_subdir: ${drive.rank_subdir:${drive.hydra_subdir:null,${now:%Y-%m-%d_%H-%M-%S},cache,${hydra.runtime.output_dir}}}
  job_logging:
    handlers:
      file:
        filename: ${drive.rank_log:${drive.job_log:${hydra.runtime.output_dir}/${hydra.job.name}.log,null,cache}}
  sweep:
    dir: ${drive.fresh_dir:multirun/cache/${now:%Y-%m-%d_%H-%M-%S}}
    subdir: ${hydra.job.num}
  job:
    chdir: false
