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

__all__ = ["NAMES", "PER_FRAME_INDEX", "DSA", "DSTA", "BaselineConfig", "FeatureBatch", "UString", "accident_scores",
           "build_baseline", "collate_features", "config_problems", "earliness_weight", "exponential_loss",
           "loss_terms", "object_mask"]

MODELS = {"dsa": DSA, "adalea": DSA, "ustring": UString, "dsta": DSTA}


def loss_terms(cfg: BaselineConfig) -> tuple[str, ...]:
    """The keys of ``model.losses(...)`` for the model ``cfg`` builds (``loss`` is the weighted total)."""
    if cfg.name in ("dsa", "adalea"):
        return ("exp", "loss")
    if cfg.name == "dsta":
        return ("exp", "video", *(("exp_frame",) if cfg.fusion == "score" else ()), "loss")
    return ("exp", "video", "kl", "ranking", *(("log_posterior",) if cfg.reference else ()), "loss")


#: the models whose reference code learns one weight per frame index (they need the clips' length to be built)
PER_FRAME_INDEX = ("ustring", "dsta")


def build_baseline(cfg: BaselineConfig, feature_dim: int, num_objects: int,
                   num_frames: int | None = None) -> nn.Module:
    """The model ``cfg.name`` names, for features of width ``feature_dim`` with ``num_objects`` object slots;
    ``num_frames`` (the clips' length) is needed by the reference UString and DSTA only."""
    problems = config_problems(cfg)
    if problems:
        raise ValueError("; ".join(problems))
    if cfg.name in PER_FRAME_INDEX:
        return MODELS[cfg.name](feature_dim, num_objects, cfg, num_frames=num_frames)
    return MODELS[cfg.name](feature_dim, num_objects, cfg)
