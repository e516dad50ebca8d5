# reinforce_mlnet, done correctly: REINFORCE with a value baseline (see drive.agent.reinforce).
defaults:
  - sac_rae
  - _self_
variant: reinforce
lr: 1.0e-3
lr_value: 1.0e-2
entropy_coef: 1.0e-3
grad_clip: 40.0
