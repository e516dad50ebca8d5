# AdaLEA (Suzuki et al., CVPR 2018): the DSA network with the adaptive loss for early anticipation, its penalty
# window moved earlier by adalea_gamma x the previous epoch's validation ATTC (the protocol's mtta, seconds).
name: adalea
embed_dim: 256
hidden_dim: 512
att_dim: 256
dropout: 0.5
adalea_gamma: 1.0
adalea_metric: mtta
