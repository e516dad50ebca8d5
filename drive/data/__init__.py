"""Datasets: one :class:`Clip` schema, readers for DADA-2000-small, DADA-2000 and DAD, validation, and the
synthetic dashcam generator (:mod:`drive.data.synthetic`). This package knows nothing of models."""

from .clip import Clip, FeatureClip
from .errors import DatasetError
from .registry import FORMATS, collate_clips, detect_format, open_dataset
from .transforms import Letterbox, Resize, make_transform

__all__ = [
    "FORMATS",
    "Clip",
    "DatasetError",
    "FeatureClip",
    "Letterbox",
    "Resize",
    "collate_clips",
    "detect_format",
    "make_transform",
    "open_dataset",
]
