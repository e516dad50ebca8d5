"""Generate synthetic dashcam clips and write them in the layouts the readers load.

Every clip is drawn from its own random stream, derived from (seed, layout, split, label, index), so a clip is
identical whatever else is generated with it, and the same seed gives byte-identical arrays.
"""

from __future__ import annotations

import json
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ...seeding import derive_rng
from ..clip import Clip
from ..dad import FPS as DAD_FPS
from ..dad import NUM_FRAMES as DAD_FRAMES
from ..dad import TOA as DAD_TOA
from ..dad import write_dad_video
from ..dada2000 import write_dada2000
from ..dada_small import write_dada_small
from ..video import atomic_write_text
from .attention import attention
from .config import SceneConfig, SynthConfig
from .render import render
from .scene import HAZARD_KINDS, in_contact, simulate, time_to_collision

LAYOUTS = ("dada_small", "dad", "dada2000")
CATEGORY = {kind: str(i) for i, kind in enumerate(HAZARD_KINDS, 1)}  # accident category folder per hazard
NEGATIVE_CATEGORY = "0"


def generate_clip(cfg: SceneConfig, rng: np.random.Generator, num_frames: int, fps: float, label: int,
                  toa: int | None = None, video_id: str = "synthetic") -> Clip:
    """One synthetic clip of ``num_frames`` frames at ``fps``; positives collide at frame ``toa``.

    The clip carries the ground-truth risk (time to collision, seconds) in ``risk`` and, in ``meta``, the
    focus maps, the hazard kind and onset frame, and whether the ego is in contact with a road user per frame.
    """
    scene = simulate(rng, cfg, num_frames, fps, label, toa)
    size = tuple(cfg.size)
    frames, boxes, visible = render(scene, size, cfg.noise, rng)
    fixations, mask, saliency, focus = attention(scene, boxes, visible, size, cfg.observers, cfg.fixation_jitter,
                                                 cfg.fixation_dropout, cfg.saliency_sigma, rng)
    fixations = np.where(mask[:, None], np.round(fixations), 0.0).astype(np.float32)
    return Clip(
        video_id=video_id, frames=frames, fps=float(fps), label=label, toa=toa,
        fixations=fixations, fixation_mask=mask, saliency=saliency,
        frame_indices=np.arange(num_frames, dtype=np.int64), source_fps=float(fps),
        risk=time_to_collision(scene).astype(np.float32),
        meta={"focus": focus, "hazard_kind": scene.style["hazard_kind"], "onset": scene.onset,
              "near_miss_kind": scene.style["near_miss_kind"], "contact": in_contact(scene)},
    )


def _risk_text(risk: np.ndarray) -> str:
    return "".join(f"{r:.4f}\n" if np.isfinite(r) else "inf\n" for r in risk)


def _toa_for(rng: np.random.Generator, cfg: SceneConfig, num_frames: int) -> int:
    low, high = cfg.toa_position
    return int(np.clip(round(rng.uniform(low, high) * num_frames), 1, num_frames - 1))


def _dada_job(args) -> tuple[str, Clip, list]:
    cfg, split, label, index = args
    out = cfg.dada_small
    rng = derive_rng(cfg.seed, "dada_small", split, label, index)
    frames = out.clip_frames + out.aug_crops * out.aug_shift
    toa = _toa_for(rng, cfg.scene, out.clip_frames) if label else None
    clip = generate_clip(cfg.scene, rng, frames, out.fps, label, toa)
    category = CATEGORY[clip.meta["hazard_kind"]] if label else NEGATIVE_CATEGORY
    width = max(3, len(str(index)))
    clip.video_id = f"{category}/{index + 1:0{width}d}"
    rows = []
    for crop in range(out.aug_crops + 1):
        start = crop * out.aug_shift
        if label and toa < start:
            continue
        rows.append((clip.video_id, label, start, start + out.clip_frames - 1, toa if label else -1))
    return split, clip, rows


def _dad_job(args) -> tuple[str, str, Clip]:
    cfg, split, label, index = args
    rng = derive_rng(cfg.seed, "dad", split, label, index)
    clip = generate_clip(cfg.scene, rng, DAD_FRAMES, DAD_FPS, label, DAD_TOA if label else None)
    return split, f"{index + 1:06d}", clip


def _jobs(cfg: SynthConfig, splits: dict) -> list:
    jobs, index = [], 0
    for split, counts in splits.items():
        for label, count in ((1, counts.positives), (0, counts.negatives)):
            for _ in range(count):
                jobs.append((cfg, split, label, index))
                index += 1
    return jobs


def _map(fn, jobs: list, workers: int):
    if workers <= 1:
        return [fn(job) for job in jobs]
    with ProcessPoolExecutor(workers) as pool:
        return list(pool.map(fn, jobs, chunksize=max(1, len(jobs) // (4 * workers))))


def generate_dataset(cfg: SynthConfig, out: str | Path, workers: int = 1) -> dict:
    """Generate every layout of ``cfg.formats`` under ``out/<layout>``; return a summary (also written as JSON).

    ``dada_small`` and ``dada2000`` hold the same clips (the second as image folders); ``dad`` holds its own
    100-frame, 20 fps clips. Each layout also gets the ground-truth risk per video frame (``risk/`` files, a
    synthetic extra the readers load into ``Clip.risk``).
    """
    unknown = set(cfg.formats) - set(LAYOUTS)
    if unknown:
        raise ValueError(f"unknown layouts {sorted(unknown)}; choose from {LAYOUTS}")
    out = Path(out)
    summary: dict = {"name": cfg.name, "seed": cfg.seed, "size": list(cfg.scene.size), "layouts": {}}
    started = time.perf_counter()
    if {"dada_small", "dada2000"} & set(cfg.formats):
        results = _map(_dada_job, _jobs(cfg, cfg.dada_small.splits), workers)
        by_split: dict[str, list] = {split: [] for split in cfg.dada_small.splits}
        for split, clip, rows in results:
            by_split[split].append((clip, rows))
        if "dada_small" in cfg.formats:
            root = out / "dada_small"
            for split, items in by_split.items():
                write_dada_small(root, split, [(c.video_id, c) for c, _ in items],
                                 [row for _, rows in items for row in rows], cfg.codec)
                for clip, _ in items:
                    acc, vid = clip.video_id.split("/")
                    atomic_write_text(root / split / "risk" / acc / f"{vid}_risk.txt", _risk_text(clip.risk))
            summary["layouts"]["dada_small"] = _split_summary(by_split)
        if "dada2000" in cfg.formats:
            root = out / "dada2000"
            everything = [(c.video_id, c) for items in by_split.values() for c, _ in items]
            write_dada2000(root, everything, {s: [c.video_id for c, _ in items] for s, items in by_split.items()})
            for video_id, clip in everything:
                atomic_write_text(root / video_id / "risk.txt", _risk_text(clip.risk))
            summary["layouts"]["dada2000"] = _split_summary(by_split)
    if "dad" in cfg.formats:
        root = out / "dad"
        by_split = {split: [] for split in cfg.dad.splits}
        for split, name, clip in _map(_dad_job, _jobs(cfg, cfg.dad.splits), workers):
            path = write_dad_video(root, split, name, clip, None)
            atomic_write_text(root / "risk" / split / path.parent.name / f"{name}.txt", _risk_text(clip.risk))
            by_split[split].append((clip, None))
        summary["layouts"]["dad"] = _split_summary(by_split)
    summary["seconds"] = round(time.perf_counter() - started, 2)
    atomic_write_text(out / "synth.json", json.dumps({"config": _plain(cfg), "summary": summary}, indent=2))
    return summary


def _split_summary(by_split: dict[str, list]) -> dict:
    return {
        split: {
            "positives": sum(c.label for c, _ in items),
            "negatives": sum(1 - c.label for c, _ in items),
            "frames": int(sum(c.num_frames for c, _ in items)),
            "list_rows": sum(len(rows) for _, rows in items) if items and items[0][1] is not None else None,
        }
        for split, items in by_split.items()
    }


def _plain(cfg: SynthConfig) -> dict:
    return json.loads(json.dumps(asdict(cfg), default=list))
