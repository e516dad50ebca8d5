# The synthetic `learning_late` preset (860 clips of 5 s, 64x152) in the DADA-2000-small layout, generated on first use.
root: data/synthetic/learning_late/dada_small
format: dada_small
train_split: training
val_split: validation
test_split: testing
frame_interval: 5
transform: none
size: null
maps: salmap
data_aug: false
synthetic_preset: learning_late
