# The synthetic `small` preset in the DADA-2000-small layout (generated on first use).
root: data/synthetic/small/dada_small
format: dada_small
train_split: training
val_split: validation
test_split: testing
frame_interval: 5       # 30 fps -> 6 steps per second, as DRIVE
transform: none         # frames are 120x288: already multiples of 8
size: null
maps: salmap
data_aug: false
synthetic_preset: small
