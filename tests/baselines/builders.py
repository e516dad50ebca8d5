"""Tiny feature clips with a learnable signal, in the per-clip DAD layout ``drive-features`` writes."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def feature_clip(rng: np.random.Generator, label: int, steps: int = 12, objects: int = 3, dim: int = 8) -> dict:
    """One clip: noise everywhere; in a positive, object 1's channels ramp up over the 6 steps before
    its accident (a cue a model has to find among the objects and in time)."""
    data = rng.normal(0, 1, (steps, objects + 1, dim)).astype(np.float32)
    det = np.zeros((steps, objects, 6), np.float32)
    det[:, : objects - 1] = [10, 10, 40, 40, 1, 1]
    det[:, 1, :4] = [60, 20, 90, 50]
    toa = int(rng.integers(steps - 4, steps - 1)) if label else None
    if label:
        ramp = np.clip((np.arange(steps) - (toa - 6)) / 6, 0, 1)
        data[:, 2] += 3 * ramp[:, None]
    data[:, objects] = 0  # the last slot is always empty
    return {"features": data, "detections": det, "label": label, "toa": toa, "fps": 5.0, "frame_size": (80, 100)}


def write_feature_split(root: str | Path, split: str, clips: int, seed: int, **sizes) -> None:
    rng = np.random.default_rng(seed)
    folder = Path(root) / "features" / split
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(clips):
        clip = feature_clip(rng, i % 2, **sizes)
        np.savez(folder / f"clip_{i:03d}.npz", data=clip["features"], det=clip["detections"],
                 labels=np.array([1 - clip["label"], clip["label"]]), ID=np.array(f"{split}/{i:03d}"),
                 toa=np.int64(-1 if clip["toa"] is None else clip["toa"]), fps=np.float64(clip["fps"]),
                 frame_size=np.array(clip["frame_size"]))


def write_feature_dataset(root: str | Path, train: int = 24, val: int = 8, test: int = 8, seed: int = 0) -> Path:
    for offset, (split, count) in enumerate((("training", train), ("validation", val), ("testing", test))):
        write_feature_split(root, split, count, seed + offset)
    return Path(root)


SMALL = {"embed_dim": 8, "hidden_dim": 8, "att_dim": 8, "latent_dim": 4}


def small(name: str, **sizes) -> dict:
    """Small sizes (``SMALL`` updated by ``sizes``) for the model ``name``, only those it reads: a size set for a
    model that does not read it is refused."""
    from drive.baselines.config import READ_BY

    return {key: value for key, value in {**SMALL, **sizes}.items() if name in READ_BY.get(key, (name,))}
