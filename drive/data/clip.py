"""The sample schema shared by every dataset format: :class:`Clip` (videos) and :class:`FeatureClip` (features)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class Clip:
    """One video clip, sampled every ``frame_interval`` source frames.

    All per-frame arrays share the first axis T (the sampled frames), and every position is in pixels of the
    returned ``frames`` (after any resize or letterbox), with (x, y) = (column, row) and the origin at the
    top-left pixel centre.

    Attributes:
        video_id: identifier unique within the dataset, e.g. ``"1/002"`` (DADA) or ``"training/positive/000123"``.
        frames: (T, H, W, 3) uint8 RGB.
        fps: frames per second of ``frames`` (the source rate divided by the frame interval).
        label: 1 for an accident clip, 0 for a normal clip.
        toa: index into ``frames`` of the accident frame (the last sampled frame at or before the annotated
            accident frame); None for negatives.
        fixations: (T, 2) float32 driver fixation (x, y) in pixels; rows where ``fixation_mask`` is False are 0.
        fixation_mask: (T,) bool, True where a ground-truth fixation exists.
        saliency: (T, H', W') float32 attention map in [0, 1], or None when the dataset has none.
        frame_indices: (T,) int64 index of each sampled frame in the source video (0-based).
        source_fps: frame rate of the source video.
        risk: (T,) float32 ground-truth time to collision in seconds (inf when no road user is on a collision
            course), known only for synthetic clips; None otherwise.
        meta: extras. Readers set ``source`` (list file and line), ``start``/``end`` (source frames) and
            ``content_box`` = (top, left, rows, cols), the pixels of ``frames`` that show the picture (all of it,
            except for the padding of a letterbox); plus format-specific keys such as ``accident_category``.
    """

    video_id: str
    frames: np.ndarray
    fps: float
    label: int
    toa: int | None
    fixations: np.ndarray
    fixation_mask: np.ndarray
    saliency: np.ndarray | None = None
    frame_indices: np.ndarray | None = None
    source_fps: float | None = None
    risk: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = len(self.frames)
        if self.frames.ndim != 4 or self.frames.shape[-1] != 3 or self.frames.dtype != np.uint8:
            raise ValueError(f"{self.video_id}: frames must be (T, H, W, 3) uint8, got "
                             f"{self.frames.shape} {self.frames.dtype}")
        if t == 0:
            raise ValueError(f"{self.video_id}: a clip needs at least one frame")
        if self.label not in (0, 1):
            raise ValueError(f"{self.video_id}: label must be 0 or 1, got {self.label}")
        if (self.toa is None) != (self.label == 0):
            raise ValueError(f"{self.video_id}: toa must be None exactly for negatives (label={self.label}, "
                             f"toa={self.toa})")
        if self.toa is not None and not 0 <= self.toa < t:
            raise ValueError(f"{self.video_id}: toa {self.toa} outside the clip's {t} frames")
        if self.fixations.shape != (t, 2) or self.fixation_mask.shape != (t,):
            raise ValueError(f"{self.video_id}: fixations must be ({t}, 2) and fixation_mask ({t},), got "
                             f"{self.fixations.shape} and {self.fixation_mask.shape}")
        if self.saliency is not None and (self.saliency.ndim != 3 or len(self.saliency) != t):
            raise ValueError(f"{self.video_id}: saliency must be ({t}, H', W'), got {self.saliency.shape}")
        for name in ("frame_indices", "risk"):
            value = getattr(self, name)
            if value is not None and value.shape != (t,):
                raise ValueError(f"{self.video_id}: {name} must be ({t},), got {value.shape}")
        if self.fps <= 0:
            raise ValueError(f"{self.video_id}: fps must be positive, got {self.fps}")

    @property
    def num_frames(self) -> int:
        return len(self.frames)

    @property
    def size(self) -> tuple[int, int]:
        """(H, W) of the frames in pixels."""
        return self.frames.shape[1], self.frames.shape[2]

    @property
    def toa_seconds(self) -> float | None:
        """Time of the accident frame from the first frame, in seconds."""
        return None if self.toa is None else self.toa / self.fps


@dataclass
class FeatureClip:
    """One clip of precomputed per-frame features (DAD's, CCD's and A3D's ``vgg16_features``), for feature-based
    models.

    Attributes:
        video_id: DAD: the clip's ``ID`` field (decoded), or the file stem when the file has none; CCD and A3D:
            the list's relative path without ``.npz``, e.g. ``positive/000353``.
        features: (T, N, D) float32; object 0 is the whole-frame feature, 1..N-1 the detected objects.
        detections: (T, N-1, 6) float32 boxes in pixels (x1, y1, x2, y2, then two columns: score and class for
            CCD, A3D and the synthetic data; DAD's consumers read them differently), or None.
        label: 1 accident, 0 normal.
        toa: accident frame index (90 for DAD positives; from ``Crash-1500.txt`` for CCD, from ``frame_labels``
            for A3D), None for negatives.
        fps: frame rate of the features (20 for DAD and A3D, 10 for CCD).
        meta: ``path`` of the file, and for CCD and A3D ``source`` (list file:line).
    """

    video_id: str
    features: np.ndarray
    label: int
    toa: int | None
    fps: float
    detections: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)
