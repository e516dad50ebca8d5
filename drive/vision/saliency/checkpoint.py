"""Load a saliency network from a checkpoint written by ``drive-train-saliency``."""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn


def load_saliency_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> nn.Module:
    """Rebuild the network named in the checkpoint with its options and load its weights (eval mode).

    The file is read with ``weights_only=True``: it holds tensors and plain values, never code.
    """
    from . import build_saliency_model  # the package imports this module, so import lazily

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: saliency checkpoint not found")
    payload = torch.load(path, map_location=map_location, weights_only=True)
    missing = {"model_name", "state_dict"} - set(payload)
    if payload.get("kind") != "saliency" or missing:
        raise ValueError(f"{path}: not a saliency checkpoint of drive (kind={payload.get('kind')!r}, "
                         f"missing {sorted(missing)})")
    model = build_saliency_model(payload["model_name"], **payload.get("model_options", {}))
    model.load_state_dict(payload["state_dict"])
    return model.eval()
