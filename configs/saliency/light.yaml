# A small CNN with MLNet's interface, practical on a laptop CPU; the default for synthetic data.
name: light
options: {}
vgg16_weights: null
checkpoint: null
