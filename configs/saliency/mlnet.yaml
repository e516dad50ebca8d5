# DRIVE's MLNet on VGG-16. Point vgg16_weights at a torchvision-format VGG-16 state dict you have on disk
# (nothing is downloaded); without it the backbone starts from random weights.
name: mlnet
options: {}
vgg16_weights: null
checkpoint: null
