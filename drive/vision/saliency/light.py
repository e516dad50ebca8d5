"""A small MLNet-shaped saliency network for CPUs and synthetic data: ``model(images) -> (saliency, bottom)``.

Same idea as :class:`~drive.vision.saliency.mlnet.MLNet` at a fraction of the cost (about 0.13 G multiply-adds
per 120x288 frame with the defaults, against ~14 G for MLNet): strided 3x3 conv stages down to stride 8,
multi-level taps (stride-4 features average-pooled to stride 8, stride-8 features, and a dilated stride-8 stage
for a wider receptive field) concatenated, an ``int_conv`` to ``out_channels`` bottom features without
activation, a 1x1 conv to one channel, an optional learned prior and a ReLU.

It takes RGB in [0, 1] and normalises with ImageNet mean/std (buffers), like MLNet, so the two are
interchangeable behind the same interface. It is trained from scratch; there are no pretrained weights.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from .mlnet import IMAGENET_MEAN, IMAGENET_STD, apply_prior, check_images, kaiming_init_, make_prior

NORMS = ("group", "batch")


def _norm(kind: str, channels: int) -> nn.Module:
    if kind == "group":
        return nn.GroupNorm(num_groups=math.gcd(8, channels), num_channels=channels)  # 8 groups when it divides
    if kind == "batch":
        return nn.BatchNorm2d(channels)
    raise ValueError(f"norm must be one of {NORMS}, got {kind!r}")


def conv_block(in_channels: int, out_channels: int, kind: str, stride: int = 1, dilation: int = 1) -> nn.Sequential:
    """3x3 conv (no bias; the norm has one) + norm + ReLU; ``stride`` 2 halves the resolution."""
    return nn.Sequential(
        nn.Conv2d(in_channels, out_channels, 3, stride=stride, padding=dilation, dilation=dilation, bias=False),
        _norm(kind, out_channels),
        nn.ReLU(inplace=True),
    )


class LightSaliency(nn.Module):
    """Light saliency network.

    Args:
        width: channels of the first stage; the stages have width, 2*width, 4*width, 4*width channels.
        out_channels: channels C of ``bottom``.
        prior_size: (h, w) cells of a learned prior (initialised to ones), or None for none.
        norm: "group" (default: GroupNorm behaves the same in train and eval mode and does not depend on the
            batch, which during pretraining is T correlated frames of one clip) or "batch".
        dropout: Dropout2d probability on the concatenated taps (0 by default).

    Input: (B, 3, H, W) RGB in [0, 1], H and W divisible by 8.
    Output: saliency (B, 1, H/8, W/8), >= 0, unnormalised; bottom (B, out_channels, H/8, W/8).
    """

    name = "light"
    stride = 8

    def __init__(
        self,
        width: int = 16,
        out_channels: int = 64,
        prior_size: tuple[int, int] | None = (6, 8),
        norm: str = "group",
        dropout: float = 0.0,
    ):
        super().__init__()
        self.out_channels = out_channels
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)
        w1, w2, w4 = width, 2 * width, 4 * width
        self.stage1 = conv_block(3, w1, norm, stride=2)  # 1/2
        self.stage2 = nn.Sequential(conv_block(w1, w2, norm, stride=2), conv_block(w2, w2, norm))  # 1/4
        self.stage3 = nn.Sequential(conv_block(w2, w4, norm, stride=2), conv_block(w4, w4, norm))  # 1/8
        self.stage4 = conv_block(w4, w4, norm, dilation=2)  # 1/8, wider context
        self.tap_channels = w2 + w4 + w4
        self.dropout = nn.Dropout2d(p=dropout)
        self.int_conv = nn.Conv2d(self.tap_channels, out_channels, kernel_size=3, padding=1)
        self.pre_final_conv = nn.Conv2d(out_channels, 1, kernel_size=1)
        for module in self.modules():
            if isinstance(module, nn.Conv2d):
                kaiming_init_(module)
        self.prior = make_prior(prior_size, "ones")

    def multilevel_features(self, images: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) in [0, 1] -> (B, 10*width, H/8, W/8): stride-4 (pooled), stride-8 and dilated taps."""
        check_images(images, self.stride)
        x = (images - self.mean) / self.std
        s4 = self.stage2(self.stage1(x))
        s8 = self.stage3(s4)
        context = self.stage4(s8)
        return torch.cat([F.avg_pool2d(s4, 2), s8, context], dim=1)

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, 3, H, W) RGB in [0, 1] -> saliency (B, 1, H/8, W/8) >= 0, bottom (B, C, H/8, W/8)."""
        bottom = self.int_conv(self.dropout(self.multilevel_features(images)))
        saliency = F.relu(apply_prior(self.pre_final_conv(bottom), self.prior))
        return saliency, bottom
