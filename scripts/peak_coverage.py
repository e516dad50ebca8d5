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

from drive.env.fixation import looked_frames, view_candidates
from drive.evaluation.dumps import load_dump
from drive.evaluation.explanation import box_distance, explanation_metrics

COLUMNS = (("explain_hazard_hit_rate", "hazard hit rate"), ("explain_hazard_first_hit_lead", "first-hit lead s"),
           ("explain_near_miss_hit_rate", "near-miss hit rate"))


def best_candidates(candidates: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """(T, 2): at every step t the one of ``candidates[t]`` (T, K, 2) nearest the target's box of the frame it
    looks at, ``boxes[min(t + 1, T - 1)]`` (T, 4, NaN where the target is not visible); the first candidate
    where no box is visible, or where several are equally near (inside the box: distance 0)."""
    seen = boxes[looked_frames(len(candidates))]
    distance = box_distance(candidates, seen[:, None, :])  # (T, K); NaN rows: no box
    best = np.where(np.isnan(distance).all(axis=1), 0, np.argmin(np.nan_to_num(distance, nan=np.inf), axis=1))
    return candidates[np.arange(len(candidates)), best].astype(np.float64)


def coverage(run_dir: Path, peaks: int = 3, max_clips: int | None = None) -> dict[str, dict[str, float]]:
    """Row name -> its explanation metrics (see the module's docstring)."""
    from drive.env import make_observer
    from drive.reporting.fusion import load_run, open_played_split
    from drive.vision.foveation import default_sigma
    from drive.vision.saliency.config import SaliencyModelConfig, build_model

    cfg, _, _, _ = load_run(run_dir)
    dump = load_dump(run_dir / "test_scores.npz")
    order = {video: i for i, video in enumerate(dump["video_ids"])}
    dataset = open_played_split(cfg, "test", max_clips)
    observer = make_observer(build_model(SaliencyModelConfig(checkpoint=cfg.saliency.checkpoint)).eval(), cfg.env,
                             "cpu")
    best_row = f"best of road ahead + top {peaks} (privileged)"
    rows: dict[str, list[np.ndarray]] = {name: [] for name in
                                         ["road ahead", *(f"peak {r}" for r in range(1, peaks + 1)), best_row]}
    kept = []
    for j in range(len(dataset)):
        clip = dataset[j]
        kept.append(order[clip.video_id])
        maps = observer.bottom_up(clip.frames)[0][:, 0].cpu().numpy()
        box = tuple(float(v) for v in clip.meta.get("content_box", (0, 0, *clip.size)))
        spacing = cfg.env.foveation_sigma or default_sigma(*clip.size)  # as the env spaces its candidates
        per_frame = np.stack([view_candidates(m, clip.size, box, peaks, spacing) for m in maps])
        seen = per_frame[looked_frames(len(per_frame))]  # (T, 1 + peaks, 2): what each step would foveate
        for r, name in enumerate(list(rows)[:-1]):
            rows[name].append(seen[:, r])
        rows[best_row].append(best_candidates(seen, np.asarray(dump["target_boxes"][kept[-1]], np.float64)))
    clips = len(dump["labels"])
    played = {key: [value[i] for i in kept] if isinstance(value, list)
              else value[kept] if isinstance(value, np.ndarray) and value.ndim and len(value) == clips else value
              for key, value in dump.items()}  # the dump's clips in the order played
    return {name: explanation_metrics({**played, "fixations": points}) for name, points in rows.items()}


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
