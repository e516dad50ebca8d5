"""What the feature layouts of UString's family share (CCD, A3D): split lists of ``<relpath>.npz <label>`` lines,
``.npz`` members read one at a time, and the shape checks of the per-object features and detections."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..fileio import ARRAY_FILE_ERRORS
from .base import read_lines, safe_join
from .errors import DatasetError

#: Split name -> list file name under ``vgg16_features/`` (UString's CCD and A3D lists).
SPLIT_LISTS = {"training": "train.txt", "testing": "test.txt"}
SPLIT_ALIASES = {"train": "training", "test": "testing"}
FEATURE_FOLDER = "vgg16_features"
#: Columns of a detection row, as UString documents them for CCD: x1, y1, x2, y2 (pixels), score, class.
DETECTION_WIDTH = 6


def split_name(split: str) -> str:
    name = SPLIT_ALIASES.get(split, split)
    if name not in SPLIT_LISTS:
        raise ValueError(f"unknown split {split!r}; expected one of {tuple(SPLIT_LISTS)} (or train/test)")
    return name


def list_path(root: Path, split: str) -> Path:
    """``<root>/vgg16_features/{train,test}.txt`` of a split."""
    return Path(root) / FEATURE_FOLDER / SPLIT_LISTS[split_name(split)]


@dataclass(frozen=True)
class FeatureEntry:
    """One line of a feature list: the ``.npz`` path relative to ``vgg16_features/``, the label, the 1-based line."""

    relpath: str
    label: int
    line: int

    @property
    def clip_id(self) -> str:
        """The relative path without ``.npz``, e.g. ``positive/000353``."""
        return self.relpath.removesuffix(".npz")


def parse_feature_list(path: Path) -> list[FeatureEntry]:
    """Every non-blank line ``<relpath>.npz <label>`` of a list file, in order; a malformed line, a label other
    than 0/1, a path escaping the folder and a repeated path are each a :class:`DatasetError` at ``path:line``."""
    entries: list[FeatureEntry] = []
    seen: dict[str, int] = {}
    for number, text in enumerate(read_lines(path), 1):
        entry = parse_feature_line(path, text, number)
        if entry is None:
            continue
        if entry.relpath in seen:
            raise DatasetError(path, f"{entry.relpath} listed twice (first on line {seen[entry.relpath]})", number)
        seen[entry.relpath] = number
        entries.append(entry)
    if not entries:
        raise DatasetError(path, "the list holds no clips")
    return entries


def parse_feature_line(path: Path, text: str, line: int) -> FeatureEntry | None:
    """One list line, or None for a blank one."""
    fields = text.split()
    if not fields:
        return None
    if len(fields) != 2:
        raise DatasetError(path, f"expected '<relpath>.npz <label>', got {text.strip()!r}", line)
    relpath, label = fields
    safe_join(path.parent, relpath, str(path), line)
    if not relpath.endswith(".npz"):
        raise DatasetError(path, f"expected a .npz path, got {relpath!r}", line)
    if label not in ("0", "1"):
        raise DatasetError(path, f"label must be 0 or 1, got {label!r}", line)
    return FeatureEntry(relpath, int(label), line)


def one_hot_label(path: Path | str, one_hot: np.ndarray) -> int:
    """1 for ``[0, 1]``, 0 for ``[1, 0]``; anything else is a :class:`DatasetError`."""
    one_hot = np.asarray(one_hot)
    if one_hot.shape != (2,) or sorted(one_hot.tolist()) != [0, 1]:
        raise DatasetError(path, f"labels must be one-hot of length 2, got {one_hot.tolist()}")
    return int(one_hot[1] == 1)


def load_members(path: Path, keys: tuple[str, ...], optional: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """The ``keys`` (all required) and ``optional`` members of a ``.npz`` file, read without pickles."""
    if not path.is_file():
        raise DatasetError(path, "feature file not found")
    try:
        with np.load(path, allow_pickle=False) as archive:
            names = set(archive.files)
            missing = [key for key in keys if key not in names]
            if missing:
                raise DatasetError(path, f"missing array(s) {missing} (has {sorted(names)})")
            return {key: archive[key] for key in (*keys, *optional) if key in names}
    except ARRAY_FILE_ERRORS as err:
        if isinstance(err, DatasetError):
            raise
        raise DatasetError(path, f"unreadable feature file: {err}") from None


def check_features(path: Path | str, features: np.ndarray, frames: int | None, key: str) -> np.ndarray:
    """(T, N, D) float32 features with T = ``frames`` (when given) and N >= 1, all finite."""
    if features.ndim != 3 or features.shape[1] < 1 or (frames is not None and len(features) != frames):
        want = f"({frames if frames is not None else 'T'}, N, D)"
        raise DatasetError(path, f"{key} must be {want} per clip, got {features.shape}")
    if not np.issubdtype(features.dtype, np.number):
        raise DatasetError(path, f"{key} must be numeric, got {features.dtype}")
    features = features.astype(np.float32)
    if not np.isfinite(features).all():
        raise DatasetError(path, f"{key} holds NaN or inf values")
    return features


def check_detections(path: Path | str, detections: np.ndarray, features: np.ndarray) -> np.ndarray:
    """(T, N - 1, 6) float32 detections matching (T, N, D) ``features``, all finite."""
    t, n = features.shape[:2]
    if detections.shape != (t, n - 1, DETECTION_WIDTH):
        raise DatasetError(path, f"detections must be ({t}, {n - 1}, {DETECTION_WIDTH}) to match features "
                                 f"{features.shape}, got {detections.shape}")
    detections = detections.astype(np.float32)
    if not np.isfinite(detections).all():
        raise DatasetError(path, "detections hold NaN or inf values")
    if problem := box_order_problem(detections):
        raise DatasetError(path, problem)
    return detections


def box_order_problem(boxes: np.ndarray) -> str | None:
    """Why (T, M, >= 4) boxes are not (x1, y1, x2, y2) corners with x1 <= x2 and y1 <= y2 (the first bad one
    named by step and slot), or None. Zero rows (padding) are in order."""
    boxes = np.asarray(boxes)
    bad = np.argwhere((boxes[..., 0] > boxes[..., 2]) | (boxes[..., 1] > boxes[..., 3]))
    if not len(bad):
        return None
    t, slot = (int(v) for v in bad[0])
    return (f"{len(bad)} box(es) are not (x1, y1, x2, y2) with x1 <= x2 and y1 <= y2, e.g. step {t}, slot {slot}: "
            f"{np.round(boxes[t, slot, :4], 2).tolist()} (corners swapped, or (x, y, w, h) boxes?)")


class ListedFeatureDataset:
    """What the list-based feature readers (CCD, A3D) share: the split's list of clips, their labels, the count.
    A subclass checks each entry's files in its own ``__init__`` after this one and reads a clip on access."""

    def __init__(self, root: str | Path, split: str, num_frames: int, fps: float):
        self.root, self.fps, self.num_frames = Path(root), fps, num_frames
        self.source = str(list_path(self.root, split))
        self.entries: list[FeatureEntry] = parse_feature_list(Path(self.source))
        self.toas: list[int | None] = []

    @property
    def labels(self) -> list[int]:
        return [entry.label for entry in self.entries]

    def __len__(self) -> int:
        return len(self.entries)
