# DSTA (Karim et al., T-ITS 2022): dynamic spatial and temporal attention + GRU, self-attention aggregation;
# fusion: score adds the score-level late fusion with a frame-only branch.
name: dsta
hidden_dim: 256
att_dim: 256
dropout: 0.5
temporal_window: 5
aux_weight: 10.0
fusion: none
fusion_weight: 0.5
