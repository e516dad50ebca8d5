# drive-synth: generate a synthetic dashcam dataset, then validate what was written.
#   drive-synth                      # the `small` preset into data/synthetic/small
#   drive-synth synth=tiny out=/tmp/tiny synth.seed=3 synth.scene.noise=0
defaults:
  - synth_schema     # the structured schema (drive.cli.synth.SynthRun): every knob exists and typos are errors
  - synth: small
  - _self_

out: data/synthetic/${synth.name}  # dataset root; each layout goes into <out>/<layout>
workers: 1                         # processes drawing clips in parallel (results do not depend on it)
validate: true                     # run the validator on every written layout and fail on any problem

hydra:
  run:
    dir: outputs/synth/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
