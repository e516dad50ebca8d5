"""A short description of a dataset split: counts, lengths, accident timing, fixation coverage."""

from __future__ import annotations

import numpy as np

from .clip import Clip


def summarize(dataset) -> dict:
    """Decode every clip of ``dataset`` once and describe it (numbers only, for printing or JSON)."""
    clips: list[Clip] = [dataset[i] for i in range(len(dataset))]
    if not clips:
        return {"clips": 0}
    positives = [c for c in clips if c.label == 1]
    lengths = np.array([c.num_frames for c in clips])
    summary = {
        "clips": len(clips),
        "positives": len(positives),
        "negatives": len(clips) - len(positives),
        "frames_per_clip": [int(lengths.min()), int(lengths.max())],
        "frame_size": list(clips[0].size),
        "fps": sorted({round(c.fps, 3) for c in clips}),
        "fixation_coverage": round(float(np.mean(np.concatenate([c.fixation_mask for c in clips]))), 3),
        "with_saliency": sum(c.saliency is not None for c in clips),
    }
    if positives:
        toa = np.array([c.toa_seconds for c in positives])
        summary["toa_seconds"] = [round(float(toa.min()), 3), round(float(np.median(toa)), 3),
                                  round(float(toa.max()), 3)]
    return summary


def format_summary(name: str, summary: dict) -> str:
    """One aligned block of ``key: value`` lines under a title."""
    lines = [name]
    lines += [f"  {key:<18} {value}" for key, value in summary.items()]
    return "\n".join(lines)
