"""Load a saliency network from a checkpoint written by ``drive-train-saliency``."""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from ...fileio import CheckpointError, load_checkpoint
from .models import build_saliency_model


def load_saliency_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> nn.Module:
    """Rebuild the network named in the checkpoint with its options and load its weights (eval mode).

    The file is read with ``weights_only=True``: it holds tensors and plain values, never code.
    """

    payload = load_checkpoint(path, map_location, kind="saliency")
    missing = {"model_name", "state_dict"} - set(payload)
    if missing:
        raise CheckpointError(f"{path}: a saliency checkpoint without {', '.join(sorted(missing))}")
    model = build_saliency_model(payload["model_name"], **payload.get("model_options", {}))
    model.load_state_dict(payload["state_dict"])
    return model.eval()
