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

from ...fileio import partial_path
from ...seeding import derive_rng
from ..base import format_events
from ..clip import Clip
from ..dad import FPS as DAD_FPS
from ..dad import NUM_FRAMES as DAD_FRAMES
from ..dad import TOA as DAD_TOA
from ..dad import synthetic_paths as dad_paths
from ..dad import write_dad_video
from ..dada2000 import synthetic_paths as dada2000_paths
from ..dada2000 import write_dada2000_index, write_dada2000_video
from ..dada_small import synthetic_paths as dada_small_paths
from ..dada_small import write_dada_small_list, write_dada_small_video
from ..video import atomic_write_text
from .attention import attention
from .config import SceneConfig, SynthConfig
from .events import event_frames, kinematics
from .render import render, visible_mask, visible_pixels
from .scene import HAZARD_KINDS, in_contact, simulate, user_time_to_collision

LAYOUTS = ("dada_small", "dad", "dada2000")
CATEGORY = {kind: str(i) for i, kind in enumerate(HAZARD_KINDS, 1)}  # accident category folder per hazard
NEGATIVE_CATEGORY = "0"


def generate_clip(cfg: SceneConfig, rng: np.random.Generator, num_frames: int, fps: float, label: int,
                  toa: int | None = None, video_id: str = "synthetic") -> Clip:
    """One synthetic clip of ``num_frames`` frames at ``fps``; positives collide at frame ``toa``.

    The clip carries the ground-truth risk (time to collision, seconds) in ``risk`` and, in ``meta``, the
    focus maps, the hazard and near-miss kinds, the event frames ``onset``, ``cue``, ``near_miss_onset`` and
    ``near_miss_cue`` (None for none; see :mod:`.events`), the (T, F) ``kinematics``, the (T, U)
    ``visible_pixels`` of every road user, and whether the ego is in contact with a road user per frame.
    """
    scene = simulate(rng, cfg, num_frames, fps, label, toa)
    size = tuple(cfg.size)
    frames, boxes, drawn = render(scene, size, cfg.noise, rng)
    fixations, mask, saliency, focus = attention(scene, boxes, drawn, size, cfg.observers, cfg.fixation_jitter,
                                                 cfg.fixation_dropout, cfg.saliency_sigma, rng)
    fixations = np.where(mask[:, None], np.round(fixations), 0.0).astype(np.float32)
    # What follows draws no random numbers, so it leaves the frames, fixations and maps above unchanged.
    ttc = user_time_to_collision(scene) if scene.users else np.full((num_frames, 0), np.inf)
    risk = ttc.min(axis=1) if scene.users else np.full(num_frames, np.inf)  # = scene.time_to_collision
    pixels = visible_pixels(scene, boxes, drawn, size)
    visible = visible_mask(pixels)
    return Clip(
        video_id=video_id, frames=frames, fps=float(fps), label=label, toa=toa,
        fixations=fixations, fixation_mask=mask, saliency=saliency,
        frame_indices=np.arange(num_frames, dtype=np.int64), source_fps=float(fps),
        risk=risk.astype(np.float32),
        meta={"focus": focus, "hazard_kind": scene.style["hazard_kind"],
              "near_miss_kind": scene.style["near_miss_kind"], "contact": in_contact(scene),
              **event_frames(scene, visible), "kinematics": kinematics(scene, ttc, visible),
              "visible_pixels": pixels},
    )


def _events_text(clip: Clip) -> str:
    return format_events({name: clip.meta[name] for name in ("onset", "cue", "near_miss_onset", "near_miss_cue")})


def _write_extras(paths: dict[str, Path], clip: Clip) -> None:
    """A video's synthetic extras: risk (text), events (text) and kinematics (.npy), each written atomically."""
    atomic_write_text(paths["risk"], _risk_text(clip.risk))
    atomic_write_text(paths["events"], _events_text(clip))
    path = paths["kinematics"]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = partial_path(path)
    np.save(tmp, clip.meta["kinematics"].astype(np.float32), allow_pickle=False)
    tmp.replace(path)


def _risk_text(risk: np.ndarray) -> str:
    return "".join(f"{r:.4f}\n" if np.isfinite(r) else "inf\n" for r in risk)


def _toa_for(rng: np.random.Generator, cfg: SceneConfig, num_frames: int) -> int:
    low, high = cfg.toa_position
    return int(np.clip(round(rng.uniform(low, high) * num_frames), 1, num_frames - 1))


def dada_video(cfg: SynthConfig, split: str, label: int, index: int) -> tuple[str, Clip, list]:
    """Video ``index`` of the DADA-style layouts: (split, full-length clip with its ``acc/vid`` id, list rows)."""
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


def dad_clip(cfg: SynthConfig, split: str, label: int, index: int) -> tuple[str, str, Clip]:
    """Clip ``index`` of the DAD layout: (split, file stem, 100-frame clip at 20 fps)."""
    rng = derive_rng(cfg.seed, "dad", split, label, index)
    clip = generate_clip(cfg.scene, rng, DAD_FRAMES, DAD_FPS, label, DAD_TOA if label else None)
    return split, f"{index + 1:06d}", clip


def _write_dada(cfg: SynthConfig, out: Path, split: str, label: int, index: int) -> dict:
    """Draw one DADA-style video and write it in every DADA layout asked for; return only its bookkeeping."""
    split, clip, rows = dada_video(cfg, split, label, index)
    record = {"split": split, "video_id": clip.video_id, "label": label, "frames": clip.num_frames, "rows": rows}
    if "dada_small" in cfg.formats:
        write_dada_small_video(out / "dada_small", split, clip.video_id, clip, cfg.codec)
        _write_extras(dada_small_paths(out / "dada_small" / split, clip.video_id), clip)
    if "dada2000" in cfg.formats:
        record["annotation"] = write_dada2000_video(out / "dada2000", clip.video_id, clip)
        _write_extras(dada2000_paths(out / "dada2000", clip.video_id), clip)
    return record


def _write_dad(cfg: SynthConfig, out: Path, split: str, label: int, index: int) -> dict:
    split, name, clip = dad_clip(cfg, split, label, index)
    path = write_dad_video(out / "dad", split, name, clip)
    _write_extras(dad_paths(path), clip)
    return {"split": split, "label": label, "frames": clip.num_frames, "rows": None}


def _jobs(cfg: SynthConfig, out: Path, splits: dict) -> list:
    jobs, index = [], 0
    for split, counts in splits.items():
        for label, count in ((1, counts.positives), (0, counts.negatives)):
            for _ in range(count):
                jobs.append((cfg, out, split, label, index))
                index += 1
    return jobs


def _map(fn, jobs: list, workers: int) -> list:
    if workers <= 1:
        return [fn(*job) for job in jobs]
    with ProcessPoolExecutor(workers) as pool:
        return list(pool.map(fn, *zip(*jobs, strict=True), chunksize=max(1, len(jobs) // (8 * workers))))


MANIFEST = "synth.json"


class OutputRefused(ValueError):
    """The generator was pointed at a folder it may not write into (it would mix with, or overwrite, other files)."""


def check_output(cfg: SynthConfig, out: str | Path) -> None:
    """Refuse to generate into ``out`` unless it is absent, empty, or a dataset this generator wrote (complete or
    interrupted) from the same config: anything else could be a user's data, which generation would overwrite."""
    out = Path(out)
    if not out.exists():
        return
    if not out.is_dir():
        raise OutputRefused(f"{out}: exists and is not a folder; the synthetic generator writes only into an empty "
                            "or absent folder")
    if not any(out.iterdir()):
        return
    how = ("choose an absent or empty folder (drive-synth out=DIR), or delete this one first if it holds only "
           "generated data")
    manifest = out / MANIFEST
    if not manifest.is_file():
        raise OutputRefused(f"{out}: not empty and holds no {MANIFEST}, so it is not a dataset this generator "
                            f"wrote; refusing to write into it. To generate on purpose, {how}")
    try:
        saved = json.loads(manifest.read_text())["config"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise OutputRefused(f"{manifest}: unreadable ({err}); refusing to write into {out}. {how}") from err
    differs = _differences(saved, _plain(cfg))
    if differs:
        raise OutputRefused(f"{out}: holds the synthetic dataset {saved.get('name')!r} (seed {saved.get('seed')}) "
                            f"written with another config ({', '.join(differs[:4])}"
                            f"{', ...' if len(differs) > 4 else ''}); refusing to mix the two. To generate on "
                            f"purpose, {how}")


def _differences(saved, wanted, prefix: str = "") -> list[str]:
    """Dotted keys whose values differ between two plain config trees, as ``key: saved -> wanted``."""
    if isinstance(saved, dict) and isinstance(wanted, dict):
        return [d for key in sorted(set(saved) | set(wanted), key=str)
                for d in _differences(saved.get(key), wanted.get(key), f"{prefix}{key}.")]
    return [] if saved == wanted else [f"{prefix[:-1]}: {saved!r} -> {wanted!r}"]


def manifest_complete(out: str | Path) -> bool:
    """Whether ``out`` holds a generated dataset whose generation finished (an interrupted one is marked so)."""
    try:
        return bool(json.loads((Path(out) / MANIFEST).read_text()).get("complete"))
    except (OSError, ValueError, AttributeError):
        return False


def generate_dataset(cfg: SynthConfig, out: str | Path, workers: int = 1) -> dict:
    """Generate every layout of ``cfg.formats`` under ``out/<layout>``; return a summary (also written as JSON).

    ``dada_small`` and ``dada2000`` hold the same clips (the second as image folders); ``dad`` holds its own
    100-frame, 20 fps clips. Each layout also gets, per video, the ground-truth risk per frame (``risk/``
    files, which the readers load into ``Clip.risk``), the event frames (``events/``) and the kinematics
    (``kinematics/``), which they load into ``Clip.meta`` (data/README.md). Clips are written as they are
    drawn, so memory does not grow with the number of clips; the list and index files are written last.

    ``out`` must be absent, empty, or a dataset generated from the same config (see :func:`check_output`): the
    manifest ``synth.json`` is written first, marked incomplete, and marked complete at the end.
    """
    unknown = set(cfg.formats) - set(LAYOUTS)
    if unknown:
        raise ValueError(f"unknown layouts {sorted(unknown)}; choose from {LAYOUTS}")
    out = Path(out)
    check_output(cfg, out)
    atomic_write_text(out / MANIFEST, json.dumps({"config": _plain(cfg), "complete": False}, indent=2))
    summary: dict = {"name": cfg.name, "seed": cfg.seed, "size": list(cfg.scene.size), "layouts": {}}
    started = time.perf_counter()
    dada_layouts = [f for f in ("dada_small", "dada2000") if f in cfg.formats]
    if dada_layouts:
        records = _map(_write_dada, _jobs(cfg, out, cfg.dada_small.splits), workers)
        by_split = {split: [r for r in records if r["split"] == split] for split in cfg.dada_small.splits}
        if "dada_small" in cfg.formats:
            for split, items in by_split.items():
                write_dada_small_list(out / "dada_small", split, [row for r in items for row in r["rows"]])
        if "dada2000" in cfg.formats:
            write_dada2000_index(out / "dada2000", [r["annotation"] for r in records],
                                 {split: [r["video_id"] for r in items] for split, items in by_split.items()})
        for layout in dada_layouts:
            summary["layouts"][layout] = _split_summary(by_split)
    if "dad" in cfg.formats:
        records = _map(_write_dad, _jobs(cfg, out, cfg.dad.splits), workers)
        summary["layouts"]["dad"] = _split_summary(
            {split: [r for r in records if r["split"] == split] for split in cfg.dad.splits})
    summary["seconds"] = round(time.perf_counter() - started, 2)
    atomic_write_text(out / MANIFEST, json.dumps({"config": _plain(cfg), "complete": True, "summary": summary},
                                                 indent=2))
    return summary


def _split_summary(by_split: dict[str, list[dict]]) -> dict:
    return {
        split: {
            "positives": sum(r["label"] for r in items),
            "negatives": sum(1 - r["label"] for r in items),
            "frames": int(sum(r["frames"] for r in items)),
            "list_rows": None if not items or items[0]["rows"] is None else sum(len(r["rows"]) for r in items),
        }
        for split, items in by_split.items()
    }


def _plain(cfg: SynthConfig) -> dict:
    return json.loads(json.dumps(asdict(cfg), default=list))
