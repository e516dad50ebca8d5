# drive-probe: a supervised GRU probe on the states the agent could see, as a floor or a ceiling for the agent.
#   drive-probe saliency.checkpoint=outputs/saliency/RUN/checkpoints/best.pt               # bottom-up floor
#   drive-probe probe.features=top_down_gt saliency.checkpoint=outputs/saliency/RUN/checkpoints/best.pt
#   drive-probe probe.features=kinematics probe.labels=onset                               # perfect perception
defaults:
  - probe_schema       # the structured schema (drive.training.probes.ProbeConfig)
  - data: synthetic_small
  - saliency: light
  - env: default
  - _self_

seed: 0
device: auto
deterministic: true
resume: null

probe:
  features: bottom_up    # bottom_up | top_down_gt (privileged) | kinematics (synthetic, perfect perception)
  labels: earliness      # earliness (the agent's weighted loss) | onset (positive from the hazard onset on)
  post_accident_loss: true  # false: positives' frames at or after the accident leave the earliness loss
  hidden_size: 64
  lr: 1.0e-3
  batch_clips: 16

train:
  epochs: 30
  protocol: corrected
  select_metric: auc_video
  keep_checkpoints: 2

hydra:
  callbacks:   # a sweep whose jobs are all refused leaves the sweep folder's multirun.yaml as it was
    sweep_record:
      _target_: drive.cli._hydra.SweepRecord
  run:
    dir: ${drive.run_dir:${resume},outputs/probe/${now:%Y-%m-%d_%H-%M-%S},probe}
  output_subdir: ${drive.hydra_subdir:${resume},${now:%Y-%m-%d_%H-%M-%S},probe,${hydra.runtime.output_dir}}
  job_logging:   # in the run folder only for the launch that holds it
    handlers:
      file:
        filename: ${drive.rank_log:${drive.job_log:${hydra.runtime.output_dir}/${hydra.job.name}.log,${resume},probe}}
  sweep:
    dir: ${drive.fresh_dir:multirun/probe/${now:%Y-%m-%d_%H-%M-%S}}
    subdir: ${hydra.job.num}
  job:
    chdir: false
