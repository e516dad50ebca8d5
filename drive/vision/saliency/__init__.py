"""Bottom-up saliency networks with one interface, and their losses.

Every model maps ``images`` (B, 3, H, W), RGB in [0, 1] (not normalised: each model normalises internally), to
``(saliency, bottom)``: saliency (B, 1, H/8, W/8) non-negative and unnormalised, bottom (B, C, H/8, W/8)
features, with C = ``model.out_channels``, ``model.stride`` = 8 and ``model.name`` the factory key.

* ``"mlnet"``: :class:`MLNet`, the reference's VGG-16 MLNet (weights from a local file, never downloaded).
* ``"light"``: :class:`LightSaliency`, a small CPU-friendly network; the default for synthetic data.
"""

from __future__ import annotations

from .checkpoint import load_saliency_checkpoint
from .light import LightSaliency
from .losses import kld_cc_loss, mlnet_loss
from .mlnet import MLNet, VGGWeightsError, count_conv_macs
from .models import SALIENCY_MODELS, build_saliency_model

__all__ = [
    "SALIENCY_MODELS",
    "LightSaliency",
    "MLNet",
    "VGGWeightsError",
    "build_saliency_model",
    "count_conv_macs",
    "kld_cc_loss",
    "load_saliency_checkpoint",
    "mlnet_loss",
]
