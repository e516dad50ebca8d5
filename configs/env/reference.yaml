# The reference environment's reward, fusion and observation behaviour (sac_ae_mlnet): static rho 0.97, strict
# threshold, negatives never rewarded, nothing for the last step, TorchFovea's pyramid and weights, and frames
# standardised with DADA's statistics (B24). Use it to reproduce published numbers, not to train new models.
defaults:
  - default
  - _self_
fusion: static
rho: 0.97
strict_threshold: true
negative_reward: reference
last_step_reward: false
pyramid_filters: reference
foveation_weights: reference
input_norm: dataset
