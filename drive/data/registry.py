"""``open_dataset``: one entry point for every format, with layout detection."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import torch

from . import ccd, features
from .a3d import A3dFeatureDataset
from .ccd import CcdDataset, CcdFeatureDataset
from .clip import Clip
from .dad import FEATURE_FOLDERS, SPLITS, DadDataset, DadFeatureDataset
from .dada2000 import ANNOTATION_FILE, Dada2000Dataset
from .dada_small import PHASES, DadaSmallDataset
from .errors import DatasetError
from .transforms import Transform, make_transform

log = logging.getLogger("drive.data")

FORMATS = {
    "dada_small": DadaSmallDataset,
    "dada2000": Dada2000Dataset,
    "dad": DadDataset,
    "dad_features": DadFeatureDataset,
    "ccd": CcdDataset,
    "ccd_features": CcdFeatureDataset,
    "a3d_features": A3dFeatureDataset,
}
#: The formats read as :class:`~drive.data.FeatureClip` (precomputed features, no frames).
FEATURE_FORMATS = ("dad_features", "ccd_features", "a3d_features")


def layouts_at(root: str | Path) -> list[str]:
    """Every layout whose marker files sit directly in ``root`` (none when it is not a folder)."""
    root = Path(root)
    found = []
    if not root.is_dir():
        return found
    if any((root / phase / f"{phase}.txt").is_file() for phase in PHASES):
        found.append("dada_small")
    if (root / ANNOTATION_FILE).is_file():
        found.append("dada2000")
    videos = root / "videos"
    if any((videos / split).is_dir() for split in SPLITS):
        found.append("dad")
    elif any((videos / name).is_dir() for name in ccd.VIDEO_FOLDERS.values()):
        found.append("ccd")  # CCD's root also holds vgg16_features/ (ccd_features): the videos decide, as for DAD
    elif (root / features.FEATURE_FOLDER).is_dir() and any((root / name).is_dir() for name in ("detections",
                                                                                                "frame_labels")):
        found.append("a3d_features")
    elif ccd.has_split_lists(root) or any((root / features.FEATURE_FOLDER / name).is_dir()
                                           for name in ccd.FEATURE_FOLDERS.values()):
        found.append("ccd_features")
    elif any((root / name).is_dir() for name in FEATURE_FOLDERS):
        found.append("dad_features")
    elif videos.is_dir():
        found.append("dad")
    return found


def nested_layouts(root: str | Path) -> list[tuple[Path, str]]:
    """(subfolder, layout) for each layout found one level below ``root``, by folder name: what ``drive-synth``
    writes (``<out>/dada_small``, ``<out>/dad``, ...)."""
    root = Path(root)
    if not root.is_dir():
        return []
    return [(sub, layout) for sub in sorted(p for p in root.iterdir() if p.is_dir()) for layout in layouts_at(sub)]


def describe_nested(nested: list[tuple[Path, str]]) -> str:
    """``holds several datasets: A (dada_small), B (dad)`` (or ``holds a dataset in a subfolder: ...``)."""
    what = "several datasets" if len(nested) > 1 else "a dataset in a subfolder"
    return f"holds {what}: " + ", ".join(f"{sub} ({layout})" for sub, layout in nested)


def detect_format(root: str | Path) -> str:
    """Name the layout found at ``root``; raise :class:`DatasetError` when none (or several) match.

    When ``root`` holds no layout itself but its subfolders do, the error names them.
    """
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(root, "dataset root is not a folder")
    found = layouts_at(root)
    if len(found) == 1:
        return found[0]
    if found:
        raise DatasetError(root, f"found several layouts ({', '.join(found)}); pass format= one of {sorted(FORMATS)}")
    nested = nested_layouts(root)
    if nested:
        raise DatasetError(root, f"{describe_nested(nested)}; open {'each' if len(nested) > 1 else 'it'} on its own, "
                                 f"e.g. open_dataset({str(nested[0][0])!r})")
    raise DatasetError(root, f"found no known layout; pass format= one of {sorted(FORMATS)}")


def open_dataset(
    root: str | Path,
    format: str = "auto",
    split: str | None = "training",
    frame_interval: int = 1,
    transform: Transform | str | None = None,
    size: tuple[int, int] | None = None,
    saliency_size: tuple[int, int] | None = None,
    **options,
):
    """Open a dataset as a sized, indexable sequence of :class:`Clip` (``FeatureClip`` for the ``FEATURE_FORMATS``).

    Args:
        root: dataset root as downloaded (or as written by ``drive-synth``).
        format: one of ``dada_small``, ``dada2000``, ``dad``, ``dad_features``, ``ccd``, ``ccd_features``,
            ``a3d_features`` or ``auto`` (detect and log it).
        split: ``training``/``validation``/``testing`` (aliases train/val/test); ``all`` for dada2000 and ccd.
        frame_interval: keep every n-th source frame; ``Clip.fps`` is the source fps divided by it.
        transform: a :class:`~drive.data.transforms.Resize`/``Letterbox``, or ``"resize"``/``"letterbox"``
            together with ``size`` = (H, W) pixels.
        saliency_size: (H', W') of ``Clip.saliency``; defaults to the frame size.
        options: format-specific keywords (e.g. ``data_aug``, ``saliency`` for ``dada_small``).
    """
    if format == "auto":
        format = detect_format(root)
        log.info("%s: detected the %s layout", root, format)
    if format not in FORMATS:
        raise ValueError(f"unknown format {format!r}; expected one of {sorted(FORMATS)} or 'auto'")
    if isinstance(transform, str):
        transform = make_transform(transform, size)
    if format in FEATURE_FORMATS:
        if transform is not None or frame_interval != 1:
            raise ValueError(f"{format} holds precomputed features: no transform or frame_interval")
        return FORMATS[format](root, split, **options)
    return FORMATS[format](root, split, frame_interval=frame_interval, transform=transform,
                           saliency_size=saliency_size, **options)


def collate_clips(clips: list[Clip]) -> dict[str, object]:
    """``DataLoader`` collate function: stack clips of equal length and size into tensors.

    Returns a dict with ``frames`` (B, T, H, W, 3) uint8, ``fixations`` (B, T, 2), ``fixation_mask`` (B, T),
    ``saliency`` (B, T, H', W') or None, ``label`` (B,), ``toa`` (B,) with -1 for negatives, ``fps`` (B,) and
    ``video_id`` (list). Clips of different lengths raise instead of being padded or dropped silently.
    """
    shapes = {c.frames.shape for c in clips}
    if len(shapes) != 1:
        raise ValueError(f"cannot batch clips of different shapes {sorted(shapes)}; use batch_size=None")
    with_saliency = [c.saliency is not None for c in clips]
    if any(with_saliency) and not all(with_saliency):
        raise ValueError("cannot batch clips with and without saliency")

    def stack(name: str) -> torch.Tensor:
        return torch.from_numpy(np.stack([getattr(c, name) for c in clips]))

    return {
        "video_id": [c.video_id for c in clips],
        "frames": stack("frames"),
        "fixations": stack("fixations"),
        "fixation_mask": stack("fixation_mask"),
        "saliency": stack("saliency") if all(with_saliency) else None,
        "label": torch.tensor([c.label for c in clips]),
        "toa": torch.tensor([-1 if c.toa is None else c.toa for c in clips]),
        "fps": torch.tensor([c.fps for c in clips]),
    }
