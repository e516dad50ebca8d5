"""The ``saliency`` config group every app shares (which network, its options, weights or checkpoint) and the
network it builds."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from .checkpoint import load_saliency_checkpoint
from .models import build_saliency_model


@dataclass
class SaliencyModelConfig:
    """The saliency network (the ``saliency`` config group)."""

    name: str = "light"
    """"light" (laptop-friendly, the default for synthetic data) or "mlnet" (DRIVE's VGG-16 MLNet)."""
    options: dict = field(default_factory=dict)
    """Keyword arguments of the network's constructor (e.g. width, out_channels, prior_init)."""
    vgg16_weights: str | None = None
    """mlnet only: a torchvision-format VGG-16 state-dict file on disk to initialise the backbone."""
    checkpoint: str | None = None
    """A saliency checkpoint of this codebase to start from (or, for the environment, to use)."""



def build_model(cfg: SaliencyModelConfig) -> torch.nn.Module:
    """The configured network: from a checkpoint of this codebase, from VGG-16 weights, or freshly initialised."""
    if cfg.checkpoint:
        return load_saliency_checkpoint(cfg.checkpoint)
    if cfg.name == "mlnet" and cfg.vgg16_weights:
        from .mlnet import MLNet

        return MLNet.from_vgg16(cfg.vgg16_weights, **cfg.options)
    return build_saliency_model(cfg.name, **cfg.options)
