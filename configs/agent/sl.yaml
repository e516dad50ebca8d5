# The paper's SL row (sac_ae_mlnet_sl, the reference's pure_sl): DRIVE's RAE encoder and decoder kept (trained by
# the reconstruction loss; the heads read its latent detached), no critic and no temperature, so the heads learn
# from the supervised anticipation and fixation losses alone. Collects deterministically (collect: auto).
defaults:
  - sac_rae
  - _self_
variant: sl
