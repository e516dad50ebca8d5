"""The field's feature anticipators beside DRIVE: DSA-RNN, AdaLEA, UString (GCRNN) and DSTA.

Each reads DAD/UString-style features, (T, 1+N, D) per clip (the frame, then N objects) with (T, N, 6) boxes,
as a padded :class:`FeatureBatch`, and gives per-step accident logits; ``model.losses(batch, out, context)``
returns its paper's loss terms and their weighted ``loss``. ``drive-train-baseline`` trains them.
"""

from __future__ import annotations

from torch import nn

from .batch import FeatureBatch, collate_features, object_mask
from .config import NAMES, BaselineConfig, config_problems
from .dsa import DSA
from .dsta import DSTA
from .losses import accident_scores, earliness_weight, exponential_loss
from .ustring import UString

__all__ = ["NAMES", "DSA", "DSTA", "BaselineConfig", "FeatureBatch", "UString", "accident_scores",
           "build_baseline", "collate_features", "config_problems", "earliness_weight", "exponential_loss",
           "object_mask"]

MODELS = {"dsa": DSA, "adalea": DSA, "ustring": UString, "dsta": DSTA}


def build_baseline(cfg: BaselineConfig, feature_dim: int, num_objects: int) -> nn.Module:
    """The model ``cfg.name`` names, for features of width ``feature_dim`` with ``num_objects`` object slots."""
    problems = config_problems(cfg)
    if problems:
        raise ValueError("; ".join(problems))
    return MODELS[cfg.name](feature_dim, num_objects, cfg)
