"""The saliency networks by name: what ``saliency.name`` chooses."""

from __future__ import annotations

from torch import nn

from .light import LightSaliency
from .mlnet import MLNet

SALIENCY_MODELS: dict[str, type[nn.Module]] = {"mlnet": MLNet, "light": LightSaliency}


def build_saliency_model(name: str, **kwargs) -> nn.Module:
    """Instantiate the saliency model registered as ``name`` with constructor ``kwargs``."""
    if name not in SALIENCY_MODELS:
        raise ValueError(f"unknown saliency model {name!r}; choose one of {sorted(SALIENCY_MODELS)}")
    return SALIENCY_MODELS[name](**kwargs)
