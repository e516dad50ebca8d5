# DRIVE's DADA-2000-small as downloaded (see data/README.md), letterboxed into 480x640 as DRIVE does.
root: data/DADA-2000-small
format: dada_small
train_split: training
val_split: validation
test_split: testing
frame_interval: 5
transform: letterbox
size: [480, 640]
maps: salmap
data_aug: true          # the released configs train with DRIVE's data_aug
synthetic_preset: null
