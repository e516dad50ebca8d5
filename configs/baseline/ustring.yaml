# UString / GCRNN (Bao et al., ACM MM 2020): object graph + graph GRU, Bayesian predictor, self-attention
# aggregation, uncertainty ranking; UString's widths (h 256, z 128) and loss weights (0.001, 10, 10).
name: ustring
hidden_dim: 256
latent_dim: 128
dropout: 0.5
edge_scale: 1.0
bayes_samples: 2
kl_weight: 1.0e-3
aux_weight: 10.0
ranking_weight: 10.0
