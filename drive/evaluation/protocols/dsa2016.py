"""The ``dsa2016`` protocol: the original DSA-RNN's ``evaluation()``.

Its definition, word for word, is :data:`DEFINITION` (what ``describe`` returns); the computation follows it."""

from __future__ import annotations

from typing import Any

import numpy as np

from .common import Metrics, _Clips, _first_alarm, _nearest_to_r80, _reference_curve

DEFINITION = """Protocol "dsa2016": ``evaluation()`` of the original DSA-RNN (smallcorgi/Anticipating-Accidents).

    Every video, positive or negative, is cut to its first ``n_frames`` = 90 steps (DAD: accident at frame 90 of
    every positive); toa and fps are not used. Counting is per video. Clips may have different lengths.

    * Thresholds: every cut score, duplicates included, in ascending order (``sorted(all_pred.flatten())``), one row
      of the P / R / Time arrays each. A threshold exactly 0 is **skipped** and its row left 0 (P = R = Time = 0):
      the reference's ``if length is not None and Th == 0: continue`` always applies, because ``length`` has been
      set to ``[90] * N`` just before. So no negative is ever a TP (unlike ustring2020's threshold 0).
    * At threshold th a video is predicted positive when a frame is >= th and a TP when a frame has
      ``score * label >= th``. P = TP / predicted, R = TP / positives, Time = 1 - mean over TP videos of
      (first TP step / n_frames), NaN when no video is a TP.
    * The rows are sorted by recall with ``np.argsort``'s **default kind**, which is not stable, and grouped by
      unique recall, **none dropped**: each group takes the maximum P and Time (NumPy's max: a NaN Time in a group
      makes its Time NaN), the **last group takes the P and Time of its row that the sort puts first**, so the tie
      order of the sort decides it. The option ``argsort`` says whose order: ``"introsort"`` (default), NumPy's
      classic introsort ported to Python (``drive.evaluation.protocols.introsort``), what NumPy 1.16 (the
      published numbers' environment, without SIMD sorts) computes, the same on every machine; ``"numpy"``, this
      process's ``np.argsort`` on the reference's very array, which on NumPy 2.x with AVX2 / AVX-512 sorts with
      SIMD sorting networks and orders ties otherwise, so it varies across machines as the reference itself does.
    * A recall-0 group (the top thresholds belong to negatives, or there are skipped zero rows) has P = 0 and
      enters the area: AP = P_0 R_0 (if R_0 != 0) + trapezoids, not extended to R = 1. (The reference then drops
      groups with a NaN precision; every threshold is some video's score, so there is none.) Its Time is NaN when
      it holds a threshold with no TP video, else 0 (zero rows only), and a Time of 0 counts in ``mtta`` as in the
      reference: exact zeros in the scores lower both AP and mTTA.
    * ``ap``: that area. ``mtta``: mean Time over the groups times ``total_seconds`` = 5 s (DSA's constant, although
      90 steps at 20 fps are 4.5 s). ``tta_r80``: Time at the recall nearest 0.8 (the lower on a tie) times 5 s.

    Choices: a group with a NaN Time (a recall-0 group with a threshold at which no video is a TP) makes the
    reference print NaN for mTTA (and for TTA@R80 if that group is nearest 0.8); here such a group is left out of
    ``mtta`` and ``tta_r80`` (it still counts in ``ap``), so both equal the reference's whenever it prints a number.
    When no group has a Time (no positive scores above 0), ``mtta`` and ``tta_r80`` are 0. Clips shorter than
    ``n_frames`` give one row per step they have (the reference's arrays are N x 90). Options: ``n_frames``
    (default 90), ``total_seconds`` (default 5.0), ``argsort`` (default ``"introsort"``, or ``"numpy"``).
    """


def _dsa2016(data: _Clips, opts: dict[str, Any]) -> Metrics:
    pos = data.positive
    n_frames, total_seconds = int(opts["n_frames"]), float(opts["total_seconds"])
    cut = [s[:n_frames] for s in data.scores]  # pred[:, 0:90] for every video; toa is not used
    values = np.concatenate(cut)
    # One row per value in ascending order (sorted(all_pred.flatten())). Rows of equal thresholds are equal, so the
    # points are computed once per distinct value and repeated; thresholds exactly 0 are skipped (Th == 0:
    # continue), their rows stay 0 at the end of the arrays.
    thresholds, repeats = np.unique(values[values > 0.0], return_counts=True)
    n_zero_rows = int(values.size - repeats.sum())
    if thresholds.size:
        first = np.stack([_first_alarm(c, thresholds) for c in cut])
        alarm = first >= 0
        tp_video = alarm & pos[:, None]  # a_t * label >= th > 0: positives only
        tp = tp_video.sum(axis=0)
        predicted = alarm.sum(axis=0)  # >= 1: every threshold is some video's value
        rel = np.where(tp_video, first / float(n_frames), 0.0).sum(axis=0)  # t_i / 90 for every TP video
        precision = tp / predicted
        recall = tp / int(pos.sum())
        time = np.full(thresholds.shape, np.nan)  # the reference's NaN where no video is a TP
        has_tp = tp > 0
        time[has_tp] = 1.0 - rel[has_tp] / tp[has_tp]
    else:
        precision = recall = time = np.empty(0)

    def rows(points: np.ndarray) -> np.ndarray:
        return np.concatenate([np.repeat(points, repeats), np.zeros(n_zero_rows)])

    curve = _reference_curve(rows(precision), rows(recall), rows(time), drop_smallest_recall=False,
                             sort=opts["argsort"])  # no unique recall dropped
    assert curve.time is not None
    defined = ~np.isnan(curve.time)  # only a recall-0 group can have a NaN time
    if not np.any(defined):  # no positive has a score above 0 and the sort put a NaN-time row first
        return {"ap": curve.ap, "mtta": 0.0, "tta_r80": 0.0}
    mtta = float(np.mean(curve.time[defined])) * total_seconds  # x 5 s whatever the clip length
    r_def, t_def = curve.recall[defined], curve.time[defined]
    tta_r80 = float(t_def[_nearest_to_r80(r_def)]) * total_seconds
    return {"ap": curve.ap, "mtta": mtta, "tta_r80": tta_r80}
