"""The ``dsa2016`` protocol: the original DSA-RNN's ``evaluation()``.

Its definition, word for word, is :data:`DEFINITION` (what ``describe`` returns); the computation follows it."""

from __future__ import annotations

from typing import Any

import numpy as np

from .common import Metrics, _Clips, _first_alarm, _nearest_to_r80, _reference_curve

DEFINITION = """Protocol "dsa2016": ``evaluation()`` of the original DSA-RNN (smallcorgi/Anticipating-Accidents).

    Every video, positive or negative, is cut to its first ``n_frames`` = 90 steps (DAD: accident at frame 90 of
    every positive); toa and fps are not used. Counting is per video. Clips may have different lengths.

    * Thresholds: every distinct cut score.
    * At threshold th a video is predicted positive when a frame is >= th and a TP when a frame has
      ``score * label >= th`` (so a negative is a TP at th = 0, as in UString). P = TP / predicted,
      R = TP / positives, Time = 1 - mean over TP videos of (first TP step / n_frames).
    * Points sorted by recall (stable) and grouped by unique recall, **none dropped**: each group takes the maximum
      P and Time, the last group its first point's. A recall-0 group (the top thresholds belong to negatives) has
      P = 0 and enters the area: AP = P_0 R_0 (if R_0 != 0) + trapezoids, not extended to R = 1.
    * ``ap``: that area. ``mtta``: mean Time over the groups times ``total_seconds`` = 5 s (DSA's constant, although
      90 steps at 20 fps are 4.5 s). ``tta_r80``: Time at the recall nearest 0.8 times 5 s.

    Choices: a recall-0 group has no TP video, so its Time is NaN in the reference, which then reports NaN for
    mTTA (and for TTA@R80 if that group is nearest 0.8); here such a group is left out of ``mtta`` and ``tta_r80``
    (it still counts in ``ap``). Thresholds come from ``np.unique`` rather than every sorted value (duplicates
    give identical points). Options: ``n_frames`` (default 90), ``total_seconds`` (default 5.0).
    """


def _dsa2016(data: _Clips, opts: dict[str, Any]) -> Metrics:
    pos = data.positive
    n_frames, total_seconds = int(opts["n_frames"]), float(opts["total_seconds"])
    cut = [s[:n_frames] for s in data.scores]  # pred[:, 0:90] for every video; toa is not used
    thresholds = np.unique(np.concatenate(cut))  # every predicted value (duplicates give identical points)
    first = np.stack([_first_alarm(c, thresholds) for c in cut])
    alarm = first >= 0
    tp_video = alarm & (pos[:, None] | (thresholds <= 0.0)[None, :])  # a_t * label >= th; 0 >= 0 for negatives
    tp = tp_video.sum(axis=0)
    predicted = alarm.sum(axis=0)  # >= 1: every threshold is some video's value
    precision = tp / predicted
    recall = tp / int(pos.sum())
    rel = np.where(tp_video, first / float(n_frames), 0.0).sum(axis=0)  # t_i / 90 for every video
    time = np.full(thresholds.shape, np.nan)
    has_tp = tp > 0
    time[has_tp] = 1.0 - rel[has_tp] / tp[has_tp]  # the reference's NaN where no video is a TP

    curve = _reference_curve(precision, recall, time, drop_smallest_recall=False)  # no unique recall dropped
    assert curve.time is not None
    defined = ~np.isnan(curve.time)  # only the recall-0 group (no TP video) has no time
    if not np.any(defined):  # pragma: no cover - every positive has a frame, so the lowest threshold has a TP
        return {"ap": curve.ap, "mtta": 0.0, "tta_r80": 0.0}
    mtta = float(np.mean(curve.time[defined])) * total_seconds  # x 5 s whatever the clip length
    r_def, t_def = curve.recall[defined], curve.time[defined]
    tta_r80 = float(t_def[_nearest_to_r80(r_def)]) * total_seconds
    return {"ap": curve.ap, "mtta": mtta, "tta_r80": tta_r80}
