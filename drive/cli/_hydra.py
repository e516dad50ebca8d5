"""What the Hydra entry points share: where the configs live and how a composed config becomes its schema."""

from __future__ import annotations

from pathlib import Path
from typing import TypeVar

from omegaconf import OmegaConf

CONFIGS = str(Path(__file__).resolve().parents[2] / "configs")

T = TypeVar("T")


def to_schema(schema: type[T], node) -> T:
    """``node`` merged into the structured ``schema``: an unknown or mistyped key anywhere is an error naming it."""
    return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(schema), node))
