"""How often the bottom-up map's highest peaks reach the hazard: the ceiling of a fixation that chooses among them.

A fixation head that picks one of a few candidate points (the view try's candidates: the road ahead and the next
frame's bottom-up peaks, ``BatchDashCamEnv.candidate_fixations``) can find the hazard only as often as one of its
candidates lies on it. This script measures that from a ``drive-train`` run: the run's saliency network makes
each test clip's bottom-up maps, and at every frame the top ``--peaks`` peaks are taken as the env takes them
(:func:`drive.env.fixation.saliency_peaks`, a fovea's width apart). It then scores fixed fixation sequences with
the explanation metrics of the run's own score dump (:func:`drive.evaluation.explanation.explanation_metrics`,
the dump's fixations replaced and nothing else):

* ``peak r``: the r-th peak of frame k at every step (``peak 1`` is ``env.fixation_source=salient_peak``);
* ``road ahead``: the picture's centre (``env.fixation_source=road_ahead``);
* ``best of road ahead + top K``: at every frame the candidate nearest the target's box, a chooser that knows
  where the hazard is (privileged): the most any choice among these candidates could reach.

Each row's hazard hit rate, first-hit lead and near-miss hit rate, as in the results pages. Nothing is trained
and nothing is written::

    python scripts/peak_coverage.py RUN [--peaks 3] [--max-clips N]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from drive.evaluation.dumps import load_dump
from drive.evaluation.explanation import explanation_metrics

COLUMNS = (("explain_hazard_hit_rate", "hazard hit rate"), ("explain_hazard_first_hit_lead", "first-hit lead s"),
           ("explain_near_miss_hit_rate", "near-miss hit rate"))


def box_distance(points: np.ndarray, box: np.ndarray) -> np.ndarray:
    """(K,) pixels from each of ``points`` (K, 2) to the box ``(x1, y1, x2, y2)`` (0 inside; NaN for a NaN box),
    the distance :func:`drive.evaluation.explanation.fovea_hits` compares with the fovea's radius."""
    x1, y1, x2, y2 = np.asarray(box, np.float64)
    dx = np.maximum(np.maximum(x1 - points[:, 0], points[:, 0] - x2), 0.0)
    dy = np.maximum(np.maximum(y1 - points[:, 1], points[:, 1] - y2), 0.0)
    return np.hypot(dx, dy)


def best_candidates(candidates: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """(T, 2): at every step t the one of ``candidates[t]`` (T, K, 2) nearest the target's box of the frame it
    looks at, ``boxes[min(t + 1, T - 1)]`` (T, 4, NaN where the target is not visible); the first candidate
    where no box is visible, or where several are equally near (inside the box: distance 0)."""
    steps = len(candidates)
    out = candidates[:, 0].astype(np.float64).copy()
    for t in range(steps):
        box = boxes[min(t + 1, steps - 1)]
        if np.all(np.isfinite(box)):
            out[t] = candidates[t, int(np.argmin(box_distance(candidates[t], box)))]
    return out


def looks(per_frame: np.ndarray) -> np.ndarray:
    """(T, ...) points of frame k -> what step t foveates: frame min(t + 1, T - 1)'s point (the sources' rule)."""
    steps = len(per_frame)
    return per_frame[np.minimum(np.arange(steps) + 1, steps - 1)]


def clip_candidates(frames_bottom_up: np.ndarray, size: tuple[int, int], box, peaks: int) -> np.ndarray:
    """(T, 1 + peaks, 2) frame pixels: per frame, the road ahead of the picture ``box`` (top, left, rows, cols),
    then the bottom-up map's ``peaks`` highest peaks a fovea's width apart (``candidate_fixations``' spacing)."""
    from drive.env.fixation import road_ahead, saliency_peaks
    from drive.vision.foveation import default_sigma

    spacing = default_sigma(*size)
    ahead = road_ahead(tuple(float(v) for v in box))
    return np.stack([np.concatenate([ahead[None], saliency_peaks(m, peaks, size, spacing)])
                     for m in frames_bottom_up])


def coverage(run_dir: Path, peaks: int = 3, max_clips: int | None = None) -> dict[str, dict[str, float]]:
    """Row name -> its explanation metrics (see the module's docstring)."""
    from drive.env import make_observer
    from drive.reporting.fusion import load_run, open_played_split
    from drive.vision.saliency.config import SaliencyModelConfig, build_model

    cfg, _, _, _ = load_run(run_dir)
    if cfg.env.foveation_sigma:
        raise SystemExit(f"error: {run_dir}: env.foveation_sigma={cfg.env.foveation_sigma}; this script spaces the "
                         "peaks by the default fovea (min(H, W) / 6)")
    dump = load_dump(run_dir / "test_scores.npz")
    order = {video: i for i, video in enumerate(dump["video_ids"])}
    dataset = open_played_split(cfg, "test", max_clips)
    observer = make_observer(build_model(SaliencyModelConfig(checkpoint=cfg.saliency.checkpoint)).eval(), cfg.env,
                             "cpu")
    rows: dict[str, list[np.ndarray]] = {}
    kept = []
    for j in range(len(dataset)):
        clip = dataset[j]
        i = order[clip.video_id]
        kept.append(i)
        bottom_up, _ = observer.bottom_up(clip.frames)
        box = clip.meta.get("content_box", (0, 0, *clip.size))
        candidates = clip_candidates(bottom_up[:, 0].cpu().numpy(), clip.size, box, peaks)
        seen = looks(candidates)  # (T, 1 + peaks, 2): what each step would foveate
        rows.setdefault("road ahead", []).append(seen[:, 0])
        for r in range(1, peaks + 1):
            rows.setdefault(f"peak {r}", []).append(seen[:, r])
        rows.setdefault(f"best of road ahead + top {peaks} (privileged)", []).append(
            best_candidates(seen, np.asarray(dump["target_boxes"][i], np.float64)))
    picked = {key: (value if not isinstance(value, list) else [value[i] for i in kept])
              for key, value in dump.items()}
    picked = {key: (np.asarray(value)[kept] if isinstance(value, np.ndarray) and np.ndim(value) > 0
                    and len(value) == len(dump["labels"]) else value) for key, value in picked.items()}
    return {name: explanation_metrics({**picked, "fixations": points}) for name, points in rows.items()}


def markdown(result: dict[str, dict[str, float]]) -> str:
    lines = ["| fixation | " + " | ".join(label for _, label in COLUMNS) + " |",
             "|---|" + "---|" * len(COLUMNS)]
    for name, metrics in result.items():
        cells = [f"{metrics[key]:.3f}" if key in metrics else "-" for key, _ in COLUMNS]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", type=Path, help="a drive-train run folder (config, checkpoint, test_scores.npz)")
    parser.add_argument("--peaks", type=int, default=3, help="bottom-up peaks per frame (the view try's 3)")
    parser.add_argument("--max-clips", type=int, default=None, help="at most N test clips, evenly spaced")
    args = parser.parse_args(argv)
    if args.peaks < 1:
        parser.error("--peaks must be at least 1")
    from drive.evaluation.dumps import DumpError
    from drive.reporting.fusion import FusionError

    try:
        result = coverage(args.run_dir, args.peaks, args.max_clips)
    except (FusionError, DumpError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(markdown(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
