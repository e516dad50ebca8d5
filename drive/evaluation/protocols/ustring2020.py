"""The ``ustring2020`` protocol: UString's ``evaluation()`` with DSTA's P@R80.

Its definition, word for word, is :data:`DEFINITION` (what ``describe`` returns); the computation follows it."""

from __future__ import annotations

from typing import Any

import numpy as np

from .common import _R80, Metrics, _Clips, _first_alarm, _nearest_to_r80, _reference_curve

DEFINITION = """Protocol "ustring2020": ``evaluation()`` of UString/DSTA (``src/eval_tools.py``) plus DSTA's P@R80.

    Frames: a positive's frames before toa (``pred[:toa]``), a negative's all T frames; a positive with toa = 0
    contributes no frame and can never be a TP. Counting is per video. Clips must have one length and one fps,
    because time is scaled by ``total_seconds = T / fps``, unless the option ``total_seconds`` is given.

    * Thresholds: ``np.arange(max(min_score, 0), 1.0, threshold_step)`` with min_score the smallest evaluated
      score and ``threshold_step = 0.001`` (CAP uses 0.1: pass ``threshold_step=0.1``).
    * At threshold th a video is predicted positive when one of its frames is >= th, and a TP when one of its frames
      has ``score * label >= th``. When the smallest score is exactly 0 the first threshold is 0, and ``0 >= 0``
      makes every **negative a TP** there (survey 3.1 trap; recall then exceeds 1); this is reproduced.
    * P = TP / predicted, R = TP / positives, Time = 1 - mean over TP videos of (first TP step / toa_i), relative to
      each clip's own toa (a TP negative, possible only at th = 0, uses toa = T + 1 as UString's loaders set, with
      first step 0). A threshold with no predicted video, or no TP video, is skipped.
    * The kept points go, in threshold order, into zero-initialised P / R / Time arrays with one row per evaluated
      frame (the rows left over stay 0). These are sorted by recall with ``np.argsort``'s **default kind**, grouped
      by unique recall, and the first group (the zero rows) is dropped. Each group takes the maximum P and Time;
      the **last group takes the P and Time of its point that the sort puts first**. That sort is not stable: among
      the tied recalls of the last group its first point is generally not the lowest threshold, and which one it
      is depends on the sort's tie order. The option ``argsort`` says whose order:

      - ``"introsort"`` (default): NumPy's classic introsort, ported to Python (module ``introsort`` of this
        package), which is what NumPy 1.16 (the published numbers' environment, without SIMD sorts) computes,
        and NumPy 2.x too where it has no SIMD sort. The same on every machine.
      - ``"numpy"``: this process's ``np.argsort`` on the reference's very array: the reference's numbers on the
        same NumPy and CPU. NumPy 2.x on an x86 CPU with AVX2 or AVX-512 sorts with SIMD sorting networks, whose
        tie order differs, so this varies across machines as the reference itself does.

      AP = P_0 R_0 + trapezoids, not extended to R = 1.
    * ``ap``: that area. ``mtta``: mean Time over the unique-recall points times total_seconds (the whole clip
      length, not toa/fps: the survey's scale error). ``tta_r80``: Time at the recall nearest 0.8 (argmin
      |R - 0.8|, the lower recall on a tie, no interpolation) times total_seconds. ``p_at_r80`` (DSTA
      ``evaluation_P_R80``): P at the **first** unique recall >= 0.8.
    * ``n_negative_tps`` (a count, not a metric): how many negatives counted as TPs at threshold 0, i.e. the number
      of negatives when the smallest score is exactly 0 (recall then exceeds 1 and AP can too), else 0.

    Choices where the code leaves the outcome open or fails, documented here:

    * The dropped first unique recall is meant to be the zero rows, and on real datasets there are always zero
      rows left. When no row is left, i.e. at least as many thresholds are kept as there are evaluated frames (tiny
      dumps only), the reference fails (IndexError, more thresholds than frames) or drops its smallest real recall
      (exactly as many); this module then keeps every point and sorts them stably, so the last group takes its
      lowest threshold.
    * A positive with toa = 0 makes the reference's ``np.min`` of an empty slice fail; here it just has no frame.
    * ``p_at_r80`` is 0 when no recall reaches 0.8 (DSTA raises IndexError). If no threshold is kept at all
      (impossible with both classes present), every metric is 0.
    * Options: ``threshold_step`` (default 0.001), ``total_seconds`` (default T / fps), ``argsort`` (default
      ``"introsort"``, or ``"numpy"``).
    """


def _ustring2020(data: _Clips, opts: dict[str, Any]) -> Metrics:
    pos = data.positive
    lengths = data.lengths
    total_seconds = opts["total_seconds"]
    if total_seconds is None:
        if np.any(lengths != lengths[0]):
            raise ValueError(
                "ustring2020 scales time by total_seconds = T / fps, which needs clips of one length; "
                "pass total_seconds=... for clips of different lengths"
            )
        if np.any(data.fps != data.fps[0]):
            raise ValueError("ustring2020 scales time by T / fps, which needs one fps; pass total_seconds=...")
        total_seconds = float(lengths[0] / data.fps[0])

    # Positives: pred[:toa] (pre-accident); negatives: all frames. A positive with toa = 0 has no frame.
    evaluated = [s[:t] if y == 1 else s for s, y, t in zip(data.scores, data.labels, data.toas, strict=True)]
    min_pred = min(float(e.min()) for e in evaluated if e.size)
    thresholds = np.arange(max(min_pred, 0.0), 1.0, opts["threshold_step"])  # a grid from the smallest score

    first = np.stack([_first_alarm(e, thresholds) for e in evaluated])  # (N, K)
    alarm = first >= 0  # the video has a frame >= th: it is predicted positive
    # A TP video has a frame with a_t * label >= th. For a negative a_t * 0 = 0 >= th holds when th <= 0, which
    # happens when the smallest score is exactly 0: negatives then count as TPs at that threshold (survey 3.1).
    tp_video = alarm & (pos[:, None] | (thresholds <= 0.0)[None, :])
    tp = tp_video.sum(axis=0)
    predicted = alarm.sum(axis=0)
    # UString's loaders give negatives toa = T + 1; only a TP negative (th = 0, first index 0) uses it.
    toa_den = np.where(pos, data.toas, lengths + 1).astype(np.float64)
    toa_den[toa_den == 0] = 1.0  # a positive with toa = 0 is never a TP; avoids 0/0 in the masked entries
    rel = np.where(tp_video, first / toa_den[:, None], 0.0).sum(axis=0)  # sum of t_i / toa_i over TP videos
    # Thresholds with no predicted positive, or with no TP video, are skipped (`continue`).
    kept = (predicted > 0) & (tp > 0)
    if not np.any(kept):
        return {"ap": 0.0, "mtta": 0.0, "tta_r80": 0.0, "p_at_r80": 0.0, "n_negative_tps": 0}
    # Negatives that count as TPs (only at th = 0): these make recall exceed 1.
    n_negative_tps = int(np.max(np.where(kept, (tp_video & ~pos[:, None]).sum(axis=0), 0)))
    n_pos = int(pos.sum())
    precision = tp[kept] / predicted[kept]
    recall = tp[kept] / n_pos  # can exceed 1 when negatives count as TPs (th = 0)
    time = 1.0 - rel[kept] / tp[kept]  # 1 - mean_i(t_i / toa_i): relative to each clip's own toa

    # The reference writes the kept points, in threshold order, into zero-initialised arrays with one row per
    # evaluated frame, sorts them with np.argsort's default (unstable) kind and drops the first unique recall, i.e.
    # the zero rows (every kept point has recall > 0). The tie order of that sort decides which point the last
    # group takes, so the same array is rebuilt and sorted as the option says. When there are not more frames than kept
    # points the reference fails or drops a real point; there the points are used as they are, ordered stably.
    n_frames = int(sum(e.size for e in evaluated))
    n_kept = precision.size
    if n_kept < n_frames:

        def rows(values: np.ndarray) -> np.ndarray:
            out = np.zeros(n_frames)
            out[:n_kept] = values
            return out

        curve = _reference_curve(rows(precision), rows(recall), rows(time), drop_smallest_recall=True,
                                 sort=opts["argsort"])
    else:
        curve = _reference_curve(precision, recall, time, drop_smallest_recall=False)
    assert curve.time is not None
    mtta = float(np.mean(curve.time)) * total_seconds  # mean over unique recalls, times the clip length
    tta_r80 = float(curve.time[_nearest_to_r80(curve.recall)]) * total_seconds
    reach = np.flatnonzero(curve.recall >= _R80)  # DSTA: precision at the FIRST unique recall >= 0.8
    p_at_r80 = float(curve.precision[reach[0]]) if reach.size else 0.0
    return {"ap": curve.ap, "mtta": mtta, "tta_r80": tta_r80, "p_at_r80": p_at_r80, "n_negative_tps": n_negative_tps}
