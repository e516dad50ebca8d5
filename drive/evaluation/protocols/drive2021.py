"""The ``drive2021`` protocol: what the DRIVE reference test reports.

Its definition, word for word, is :data:`DEFINITION` (what ``describe`` returns); the computation follows it."""

from __future__ import annotations

from typing import Any

import numpy as np
from sklearn.metrics import roc_auc_score

from .common import Metrics, _Clips, _count_at_least, _fixation_distance, _reference_curve

DEFINITION = """Protocol "drive2021": what the DRIVE reference test (main_sac.py::test) reports, quirks included.

    Written so that published DRIVE numbers can be compared. toa is the step index of the accident frame (the
    reference's foa = int(toa_seconds * fps), without its float rounding, B9). Each positive needs at least one
    frame at or after toa (toa < T; the reference's max() over pred[toa:] fails otherwise). Clips may have
    different lengths and per-clip fps (the reference batches equal lengths only, B26).

    * ``ap`` (``evaluation_accident_new``): frame-level counting. Positives contribute their frames **at and
      after** toa (post-onset: recognition after the fact, not anticipation; B22 last item); negatives all their
      frames. At each of the 11 thresholds ``np.arange(0, 1.1, 0.1)`` with the first +1e-6 and the last -1e-6
      (NumPy's values, e.g. 0.30000000000000004; the code's comment says "9-points"): TP = positive frames >= th,
      FN = the other positive frames, FP = negative frames >= th, P = TP / (TP + FP), R = TP / (TP + FN). When
      TP + FP = 0 both P **and R** are left 0 (B22: the undefined precision also zeroes recall). Points are sorted
      by recall (stable), grouped by unique recall, the **smallest unique recall is dropped** unless it is the only
      one (B22, even when it is not 0), each group takes its maximum precision except the **last group, which takes
      its first point's precision** (B22; with the stable order the lowest threshold, i.e. the lowest precision at
      the largest recall). AP = P_0 R_0 (if R_0 != 0) + trapezoids; the curve is **not extended to R = 1** (B22).
      The reference sorts with ``np.argsort``'s default kind, which is not stable; but NumPy's classic introsort
      insertion-sorts 16 elements or fewer, which is stable, so on the reference's 11 points the stable order is
      the one it gets without SIMD sorts (NumPy 1.x, or 2.x on a CPU without them). On NumPy 2.x with AVX2 or
      AVX-512, ``np.argsort`` sorts with SIMD networks and the reference's own AP can come out otherwise.
    * ``p05``, ``r05``: the same frame-level P and R at the single threshold 0.5 (0 when undefined).
    * ``auc_video`` (``evaluation_auc_scores(pos_only=True)``): ``roc_auc_score`` of the video scores; a positive's
      score is the max over its frames from toa on, a **negative's score is its last frame's score only** (B8:
      int(-1/fps * fps) = -1 slices pred[-1:]).
    * ``auc_frame``: ``roc_auc_score`` over the frames from toa on of positives and all frames of negatives, each
      labelled with its video's label.
    * ``mtta`` (``evaluate_earliness``, threshold 0.5): for each positive with any frame >= 0.5 **anywhere in the
      clip** (after the accident included, B23), max(toa/fps - first_alarm/fps, 0) seconds; a late alarm counts 0
      and **stays in the denominator** (B23), a positive that never alarms is left out; the mean over the counted
      positives, 0 when there is none. Negatives are ignored.
    * ``fixation_distance`` (``evaluation_fixation``, when fixations are given): per video the frames whose
      ground-truth **x > 0** (only x is checked; restricted further to ``gt_fixation_mask`` when one is given),
      the mean Euclidean distance over them; videos with none are skipped; the mean over videos (the reference's
      NaN when no video qualifies becomes an absent key). ``n_fixation_videos`` counts the videos used.

    No options.
    """


_DRIVE_THRESHOLDS = np.arange(0.0, 1.1, 0.1)  # NumPy's values, e.g. 0.30000000000000004, as the reference
_DRIVE_THRESHOLDS[0] += 1e-6
_DRIVE_THRESHOLDS[-1] -= 1e-6


def _drive_frame_pr(pos_frames: np.ndarray, neg_frames: np.ndarray, thresholds: np.ndarray) -> tuple:
    """``compute_metrics_noTime``: frame-level precision and recall; undefined values stay 0."""
    tp = _count_at_least(pos_frames, thresholds).astype(np.float64)
    fp = _count_at_least(neg_frames, thresholds).astype(np.float64)
    return _drive_pr_from_counts(tp, fp, pos_frames.size - tp)


def _drive_pr_from_counts(tp: np.ndarray, fp: np.ndarray, fn: np.ndarray) -> tuple:
    """Precision and recall from frame counts (arrays of any shape), the reference's undefined values left 0."""
    defined = tp + fp > 0  # B22: when TP + FP == 0 the loop `continue`s, so recall is left 0 as well
    precision = np.where(defined, tp / np.where(defined, tp + fp, 1.0), 0.0)
    has_pos = tp + fn > 0
    recall = np.where(defined & has_pos, tp / np.where(has_pos, tp + fn, 1.0), 0.0)
    return precision, recall


def _drive2021(data: _Clips, opts: dict[str, Any]) -> Metrics:
    pos = data.positive
    for i in np.flatnonzero(pos):
        if data.toas[i] >= data.scores[i].size:
            raise ValueError(
                f"drive2021: positive clip {i} has toa = {data.toas[i]} = its length, so no post-onset frame; the "
                "reference's max() over pred[toa:] fails on it"
            )
    # AP (evaluation_accident_new): positives use pred[foa:], the frames AT AND AFTER the accident (B22, last item);
    # negatives use all frames.
    post = [data.scores[i][data.toas[i] :] for i in np.flatnonzero(pos)]
    negs = [data.scores[i] for i in np.flatnonzero(~pos)]
    pos_frames = np.sort(np.concatenate(post))
    neg_frames = np.sort(np.concatenate(negs))
    precision, recall = _drive_frame_pr(pos_frames, neg_frames, _DRIVE_THRESHOLDS)  # 11 thresholds ("9-points")
    ap = _reference_curve(precision, recall, None, drop_smallest_recall=True).ap
    p05, r05 = _drive_frame_pr(pos_frames, neg_frames, np.array([0.5]))  # same frames, threshold 0.5

    # evaluation_auc_scores(pos_only=True)
    video_scores = [
        float(s[t:].max()) if y == 1 else float(s[-1])  # B8: int(-1/fps * fps) = -1, a negative's last frame only
        for s, y, t in zip(data.scores, data.labels, data.toas, strict=True)
    ]
    auc_video = float(roc_auc_score(data.labels, video_scores))
    frame_scores = np.concatenate(post + negs)  # frame path: toa <= 0 reset to 0, so negatives use every frame
    frame_labels = np.concatenate([np.ones(sum(p.size for p in post)), np.zeros(sum(n.size for n in negs))])
    auc_frame = float(roc_auc_score(frame_labels, frame_scores))

    # evaluate_earliness(thresh=0.5)
    lead, counted = 0.0, 0
    for i in np.flatnonzero(pos):
        alarms = np.flatnonzero(data.scores[i] >= 0.5)  # B23: first alarm over the whole clip, after toa included
        if alarms.size:
            toa_s = data.toas[i] / data.fps[i]
            lead += max(toa_s - alarms[0] / data.fps[i], 0.0)  # B23: a late alarm counts as 0 ...
            counted += 1  # ... and stays in the denominator; positives that never alarm are left out
    mtta = lead / counted if counted else 0.0

    out: Metrics = {
        "ap": ap,
        "p05": float(p05[0]),
        "r05": float(r05[0]),
        "auc_video": auc_video,
        "auc_frame": auc_frame,
        "mtta": float(mtta),
    }
    out.update(_fixation_distance(data, "drive2021"))
    return out
