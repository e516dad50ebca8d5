# drive-synth: generate a synthetic dashcam dataset, then validate what was written.
#   drive-synth                      # the `small` preset into data/synthetic/small
#   drive-synth synth=tiny out=/tmp/tiny synth.seed=3 synth.scene.noise=0
#   drive-synth synth=bench boxes_only=true workers=2   # add the boxes files to a dataset written before them
defaults:
  - synth_schema     # the structured schema (drive.cli.synth.SynthRun): every knob exists and typos are errors
  - synth: small
  - _self_

out: data/synthetic/${synth.name}  # dataset root; each layout goes into <out>/<layout>
workers: 1                         # processes drawing clips in parallel (results do not depend on it)
validate: true                     # run the validator on every written layout and fail on any problem
boxes_only: false                  # only add the missing ground-truth boxes/ files to the dataset at out (same config)

hydra:
  help:
    app_name: drive-synth
    header: |
      drive-synth: generate a synthetic dashcam dataset from a preset (synth=tiny|small|bench), then validate it.
        out=DIR          the dataset root (each layout in DIR/<layout>): absent, empty, or this preset's dataset
        workers=N        processes drawing clips in parallel (results do not depend on it)
        validate=false   skip the validator
        boxes_only=true  write nothing but the missing ground-truth boxes/ files of the dataset at out, generated
                         earlier from the same config (complete, same synth.json): each clip is re-simulated,
                         no frame is rendered or rewritten, e.g. drive-synth synth=bench boxes_only=true workers=2
        any knob of the preset: synth.seed=3 synth.scene.noise=0 synth.formats=[dada_small,dad]
  run:
    dir: ${drive.fresh_dir:outputs/synth/${now:%Y-%m-%d_%H-%M-%S}}   # a folder of its own, also for two launches in one second
  sweep:
    dir: ${drive.fresh_dir:multirun/synth/${now:%Y-%m-%d_%H-%M-%S}}
    subdir: ${hydra.job.num}
  output_subdir: ${drive.hydra_subdir:null,${now:%Y-%m-%d_%H-%M-%S},synth,${hydra.runtime.output_dir}}   # Hydra's record and log
  job_logging:   # only in a folder this launch may claim (absent or empty, not held by another process)
    handlers:
      file:
        filename: ${drive.rank_log:${drive.job_log:${hydra.runtime.output_dir}/${hydra.job.name}.log,null,synth}}
  job:
    chdir: false
