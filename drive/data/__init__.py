"""Datasets: one :class:`Clip` schema, readers for DADA-2000-small, DADA-2000 and DAD, validation, and the
synthetic dashcam generator (:mod:`drive.data.synthetic`). This package knows nothing of models."""

from .clip import Clip, FeatureClip
from .config import DataConfig, ensure_data, open_split
from .errors import DatasetError
from .registry import FORMATS, collate_clips, detect_format, open_dataset
from .transforms import Letterbox, Resize, make_transform

__all__ = [
    "FORMATS",
    "Clip",
    "DataConfig",
    "DatasetError",
    "FeatureClip",
    "Letterbox",
    "Resize",
    "collate_clips",
    "detect_format",
    "ensure_data",
    "make_transform",
    "open_dataset",
    "open_split",
]
