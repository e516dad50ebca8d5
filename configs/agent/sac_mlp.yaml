# sac_mlnet: SAC without the RAE; the accident head reads the max-pooled half of the state, the fixation head
# the average-pooled half.
defaults:
  - sac_rae
  - _self_
variant: sac_mlp
