"""Per-object feature files for the synthetic CCD, A3D and DAD layouts: a deterministic stand-in for VGG-16.

The real feature files hold a 4096-d VGG-16 fc7 vector for the whole frame (object 0) and for each of up to 19
detected boxes. The generator has no CNN, so it writes, in their place, a small hand-made descriptor of
``feature_dim`` numbers per object, enough for the feature readers and the feature-based baselines to run
without real data (``drive-features`` computes real CNN features from the videos):

* the crop's mean RGB / 255 over a g x g grid of cells (3 g^2 numbers, g the largest with 3 g^2 + 5 <= dim),
* then the box geometry x1 / W, y1 / H, x2 / W, y2 / H and its area / (H W),
* then zeros up to ``feature_dim``.

Object 0's box is the whole frame; objects 1..19 are the ground-truth boxes of the visible road users, largest
first, zero-padded (features and detections) when fewer are visible, as DAD and UString pad. The detections
are those boxes as ``x1, y1, x2, y2, score, class`` (:data:`~drive.data.base.BOX_COLUMNS`).
"""

from __future__ import annotations

import numpy as np

OBJECTS = 19  # detected objects per frame in DAD, CCD and A3D
GEOMETRY = 5  # x1/W, y1/H, x2/W, y2/H, area/(HW)


def grid_size(dim: int) -> int:
    """g, the grid of a ``dim``-d descriptor: the largest with 3 g^2 + 5 <= dim (``dim`` >= 8)."""
    if dim < 3 + GEOMETRY:
        raise ValueError(f"feature_dim must be at least {3 + GEOMETRY}, got {dim}")
    return int(np.sqrt((dim - GEOMETRY) / 3))


def describe(frame: np.ndarray, box: np.ndarray, dim: int) -> np.ndarray:
    """(dim,) float32 descriptor of the (x1, y1, x2, y2) pixel box of an (H, W, 3) uint8 frame (module docstring)."""
    h, w = frame.shape[:2]
    g = grid_size(dim)
    x1, y1, x2, y2 = (float(v) for v in box[:4])
    c0, r0 = min(int(np.floor(x1)), w - 1), min(int(np.floor(y1)), h - 1)
    c1, r1 = max(int(np.ceil(x2)), c0 + 1), max(int(np.ceil(y2)), r0 + 1)
    crop = frame[r0:r1, c0:c1].astype(np.float32) / 255.0
    out = np.zeros(dim, np.float32)
    cells = [cell.reshape(-1, 3).mean(axis=0) if cell.size else np.zeros(3, np.float32)
             for band in np.array_split(crop, g, axis=0) for cell in np.array_split(band, g, axis=1)]
    out[:3 * g * g] = np.concatenate(cells)
    out[3 * g * g:3 * g * g + GEOMETRY] = (x1 / w, y1 / h, x2 / w, y2 / h, (x2 - x1) * (y2 - y1) / (h * w))
    return out


def object_features(frames: np.ndarray, boxes: np.ndarray, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """(T, 1 + 19, dim) float32 features and (T, 19, 6) float32 detections of a clip's (T, H, W, 3) frames and
    (T, U, 6) ground-truth boxes (:func:`~.render.ground_truth_boxes`, in pixels of ``frames``)."""
    t, h, w = frames.shape[:3]
    features = np.zeros((t, 1 + OBJECTS, dim), np.float32)
    detections = np.zeros((t, OBJECTS, 6), np.float32)
    whole = np.array([0, 0, w, h], np.float32)
    for k in range(t):
        features[k, 0] = describe(frames[k], whole, dim)
        shown = np.flatnonzero(boxes[k, :, 4] > 0)
        area = (boxes[k, shown, 2] - boxes[k, shown, 0]) * (boxes[k, shown, 3] - boxes[k, shown, 1])
        for slot, user in enumerate(shown[np.argsort(-area, kind="stable")][:OBJECTS]):
            features[k, 1 + slot] = describe(frames[k], boxes[k, user], dim)
            detections[k, slot] = boxes[k, user]
    return features, detections
