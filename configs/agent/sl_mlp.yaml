# Supervised losses only and no RAE encoder either: the heads read the max/avg halves of the state as in sac_mlp.
# Two components away from DRIVE (critic and encoder); the paper's SL row is agent=sl.
defaults:
  - sac_rae
  - _self_
variant: sl_mlp
