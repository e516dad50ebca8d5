# The reference environment's reward and fusion behaviour (sac_ae_mlnet): static rho 0.97, strict threshold,
# negatives never rewarded. Use it to reproduce published numbers, not to train new models.
defaults:
  - default
  - _self_
fusion: static
rho: 0.97
strict_threshold: true
negative_reward: reference
