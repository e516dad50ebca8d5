"""A short description of a dataset split: counts, lengths, accident timing, fixation coverage."""

from __future__ import annotations

import numpy as np

from .clip import FeatureClip


def summarize(dataset) -> dict:
    """Read every clip of ``dataset`` once and describe it (numbers only, for printing or JSON). Clips are read
    one at a time and only their statistics kept, so memory does not grow with the split. Feature clips
    (``dad_features``, ``ccd_features``, ``a3d_features``) report their (slots, dim) instead of frames."""
    if len(dataset) == 0:
        return {"clips": 0}
    labels, lengths, rates, toas = [], [], set(), []
    sizes, fixated, frames, with_saliency, with_boxes = set(), 0, 0, 0, 0
    features = None
    for i in range(len(dataset)):
        clip = dataset[i]
        labels.append(clip.label)
        rates.add(round(clip.fps, 3))
        if clip.toa is not None:
            toas.append(clip.toa / clip.fps)
        if isinstance(clip, FeatureClip):
            lengths.append(len(clip.features))
            sizes.add(tuple(clip.features.shape[1:]))
            with_boxes += clip.detections is not None
            features = True
            continue
        lengths.append(clip.num_frames)
        sizes.add(tuple(clip.size))
        fixated += int(clip.fixation_mask.sum())
        frames += clip.num_frames
        with_saliency += clip.saliency is not None
        with_boxes += "boxes" in clip.meta
    lengths = np.array(lengths)
    positives = int(np.sum(labels))
    summary = {
        "clips": len(labels),
        "positives": positives,
        "negatives": len(labels) - positives,
        ("steps_per_clip" if features else "frames_per_clip"): [int(lengths.min()), int(lengths.max())],
        ("slots_and_dim" if features else "frame_size"): [list(s) for s in sorted(sizes)] if len(sizes) > 1
        else list(next(iter(sizes))),
        "fps": sorted(rates),
    }
    if features:
        summary["with_boxes"] = with_boxes
    else:
        summary.update(fixation_coverage=round(fixated / frames, 3), with_saliency=with_saliency,
                       with_boxes=with_boxes)
    if toas:
        toa = np.array(toas)
        summary["toa_seconds"] = [round(float(toa.min()), 3), round(float(np.median(toa)), 3),
                                  round(float(toa.max()), 3)]
    return summary


def format_summary(name: str, summary: dict) -> str:
    """One aligned block of ``key: value`` lines under a title."""
    lines = [name]
    lines += [f"  {key:<18} {value}" for key, value in summary.items()]
    return "\n".join(lines)
