# The synthetic `bench` preset (1,450 clips of 8 s) in the DADA-2000-small layout, generated on first use.
root: data/synthetic/bench/dada_small
format: dada_small
train_split: training
val_split: validation
test_split: testing
frame_interval: 5
transform: none
size: null
maps: salmap
data_aug: false
synthetic_preset: bench
