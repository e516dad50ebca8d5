# sac_ae_mlnet_sl's intent: supervised anticipation and fixation losses only (no critic, no temperature).
defaults:
  - sac_rae
  - _self_
variant: sl
