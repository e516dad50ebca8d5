# DSA-RNN (Chan et al., ACCV 2016): soft attention over objects + LSTM, the exponential loss.
name: dsa
embed_dim: 256
hidden_dim: 512
att_dim: 256
dropout: 0.5
