"""The ``corrected`` protocol: this project's definition.

Its definition, word for word, is :data:`DEFINITION` (what ``describe`` returns); the computation follows it."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
from sklearn.metrics import average_precision_score, roc_auc_score

from .common import _R80, Metrics, _Clips, _count_at_least, _first_alarm, _fixation_distance, fpr_suffix

DEFINITION = """Protocol "corrected": anticipation measured on pre-accident frames, lead times in real seconds.

    Frames. A positive is scored on its frames strictly before toa (steps 0 .. toa-1). Nothing after the accident
    is ever looked at, so an alarm at or after toa is a miss. A negative is scored on a window of its first
    frames matched to the positives' pre-accident lengths (``negatives="matched"``, the default), or on all its
    frames (``negatives="whole"``, this protocol's definition before matched windows, kept for comparison): the
    positives' pre-accident durations d = toa / fps seconds
    are sorted, the i-th of the N negatives (in order) gets the one at index floor((i + 0.5) / N x P) of the P
    positives, and is scored on its steps 0 .. w-1 with w = round(d x its fps), at least 1 and at most its
    length. With matched windows a score that depends only on time sees the same times in both classes, so it
    earns video AUC 0.5 wherever the accidents fall in their clips; on whole negatives such a score that rises
    with time gets an AUC below 0.5 as soon as accidents come before the clips' ends (``auc_clock`` below;
    ``scripts/clock_artefact.py``). The windows are fixed once on the evaluated set: a bootstrap resample keeps
    each video's own. Clips may have different lengths and rates (per-clip fps). Every video counts; none is
    dropped.

    Video score. The maximum over the scored frames. A positive with toa = 0 has no pre-accident frame: its video
    score is 0 (the lowest possible, tied with any negative scoring 0 everywhere), it can never be detected, and it
    stays in every denominator.

    Keys.

    * ``ap``: ``sklearn.metrics.average_precision_score(labels, video_scores)`` (step-wise, video level).
    * ``auc_video``: ``roc_auc_score(labels, video_scores)``.
    * ``auc_frame``: ``roc_auc_score`` over the scored frames, each labelled with its video's label; absent when
      no positive has a pre-accident frame.
    * Threshold sweep: the thresholds are the distinct scores > 0 of the scored frames; a frame alarms when its
      score is >= the threshold, so a score of 0 never alarms. At threshold th a positive is detected when one of
      its pre-accident frames alarms; its lead time is (toa - first alarm step) / fps seconds, with its own toa and
      fps; a missed positive has lead time 0. recall(th) = detected / positives; precision(th) = detected /
      (detected + negatives with an alarm); TTA(th) = mean lead time over **all** positives (misses count 0).
    * ``mtta``: the mean, over the distinct recall levels r > 0 reached by the sweep, of the largest TTA(th) among
      the thresholds with recall r. This is the field's average over unique recalls (UString), in real seconds,
      with every group (the last included) taking its best point. Each TTA(th) is a mean over all positives in
      which a positive missed at th counts 0 s, so misses count 0 s in ``mtta`` too (at every recall level
      below 1 some positives are misses). 0 when no threshold detects a positive.
    * ``tta_r80``: TTA at recall 0.8, linearly interpolated on the points (0, 0) (never alarm) and (r, best TTA at
      r). TTA counts misses as 0 s (at recall 0.8 a fifth of the positives are misses contributing 0 s), so the
      interpolation is the expected lead time of the randomised mix of the two neighbouring operating points. 0
      when no threshold reaches recall 0.8.
    * ``tta_fpr10``, ``recall_fpr10``: lead time at a fixed false-alarm rate. A negative clip alarms at th when
      any of its frames is >= th (its video score is >= th); FPR(th) = alarming negatives / negatives, which
      does not increase with th. The candidate thresholds are those of the sweep plus +inf (where nothing alarms
      and FPR = 0, so one is always admissible); the operating point is the **lowest** candidate with
      FPR(th) <= 0.1 (a threshold of 0, where every negative alarms, is never admissible). There, ``tta_fpr10``
      = TTA(th), the mean lead time over **all** positives with misses (no pre-accident frame >= th) counting
      0 s, and ``recall_fpr10`` = recall(th). Both are 0 when only +inf is admissible. The option ``fpr``
      (default 0.1, in (0, 1)) sets the rate, and the key suffix is its percentage: ``fpr=0.05`` reports
      ``tta_fpr5`` and ``recall_fpr5``, ``fpr=0.025`` ``tta_fpr2_5``. With fewer than 1 / fpr negatives the
      rate admits no false alarm at all.
    * ``p_at_r80``: the largest precision(th) among the thresholds with recall >= 0.8 (interpolated precision);
      0 when none reaches it.
    * ``tta05``: TTA at threshold 0.5 (mean over all positives, misses 0).
    * ``p05``, ``r05``: video-level precision and recall of the rule video score >= 0.5; p05 = 0 when no video is
      predicted positive.
    * ``fixation_distance`` (when fixations are given): per video, the mean Euclidean distance over the frames
      where ``gt_fixation_mask`` is True, or, without a mask, where the ground truth is not (0, 0); videos with no
      valid frame are skipped; the mean over videos. ``n_fixation_videos`` counts the videos used.

    Caveat: like every threshold-averaged mTTA, ``mtta`` rewards alarming early at low thresholds (uniform random
    scores get a long one); read it with ``ap`` and ``p_at_r80``, or read ``tta_fpr10``, which fixes the false
    alarms first.
    * ``auc_clock``: ``auc_video`` of the clip-blind clock of these scores, each clip's score at step t replaced by
      the mean score of every clip that has a step t, on the same scored frames. It is what the scores' shape over
      time alone earns: near 0.5 when the protocol gives a clock nothing (matched windows), below 0.5 when it
      penalises one, above when the clips' timing itself tells the classes apart.

    Options: ``fpr`` (default 0.1); ``negatives`` ("matched", the default, or "whole").
    """


def matched_windows(labels: np.ndarray, toas: np.ndarray, fps: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Per clip, the leading steps ``corrected`` scores with ``negatives="matched"`` (see :data:`DEFINITION`): a
    positive's toa; the i-th negative's matched window w, 1 <= w <= its length."""
    positive = labels == 1
    durations = np.sort(toas[positive] / fps[positive])
    ends = np.where(positive, toas, lengths).astype(np.int64)
    negatives = np.flatnonzero(~positive)
    if durations.size and negatives.size:
        picks = np.minimum(((np.arange(negatives.size) + 0.5) / negatives.size * durations.size).astype(np.int64),
                           durations.size - 1)
        windows = np.rint(durations[picks] * fps[negatives]).astype(np.int64)
        ends[negatives] = np.clip(windows, 1, lengths[negatives])
    return ends


def fixed_windows(data: _Clips) -> _Clips:
    """``data`` with its matched windows fixed, so that a resample of it keeps each video's own."""
    return replace(data, ends=matched_windows(data.labels, data.toas, data.fps, data.lengths))


def scored_frames(data: _Clips, negatives: str = "matched") -> list[np.ndarray]:
    """The frames ``corrected`` scores, per clip: a positive's before its accident; a negative's all
    (``negatives="whole"``) or its matched window (``"matched"``; the windows fixed in ``data`` if they are)."""
    if negatives == "whole":
        ends = np.where(data.labels == 1, data.toas, data.lengths)
    else:
        ends = data.ends if data.ends is not None else fixed_windows(data).ends
    return [s[:end] for s, end in zip(data.scores, ends, strict=True)]


def _video_scores(scored: list[np.ndarray]) -> np.ndarray:
    return np.array([float(e.max()) if e.size else 0.0 for e in scored])  # toa = 0: no frame, video score 0


def clock_auc(data: _Clips, scored: list[np.ndarray]) -> float:
    """``auc_video`` of the step-mean clock (each step's mean score over the clips that have it), scored on the
    frames ``scored`` keeps of each clip."""
    longest = int(data.lengths.max())
    total, count = np.zeros(longest), np.zeros(longest)
    for s in data.scores:
        total[: s.size] += s
        count[: s.size] += 1
    clock = total / count
    return float(roc_auc_score(data.labels, _video_scores([clock[: e.size] for e in scored])))


def _corrected(data: _Clips, opts: dict[str, Any]) -> Metrics:
    pos = data.positive
    n_pos = int(pos.sum())
    scored = scored_frames(data, opts["negatives"])
    video = _video_scores(scored)

    out: Metrics = {
        "ap": float(average_precision_score(data.labels, video)),
        "auc_video": float(roc_auc_score(data.labels, video)),
        "auc_clock": clock_auc(data, scored),
    }
    frame_scores = np.concatenate(scored)
    frame_labels = np.repeat(data.labels, [e.size for e in scored])
    if frame_labels.min() != frame_labels.max():  # undefined when no positive has a pre-accident frame
        out["auc_frame"] = float(roc_auc_score(frame_labels, frame_scores))

    pos_idx = np.flatnonzero(pos)

    def lead_times(thresholds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(n_pos, K) detected flags and lead times in seconds; a miss has lead time 0."""
        firsts = np.stack([_first_alarm(scored[i], thresholds) for i in pos_idx])
        detected = firsts >= 0  # only pre-accident frames are scored: an alarm at or after toa is a miss
        lead = np.where(detected, (data.toas[pos_idx, None] - firsts) / data.fps[pos_idx, None], 0.0)
        return detected, lead

    # Sweep: every distinct score > 0 of the scored frames is a threshold (alarm iff score >= th; 0 never alarms).
    thresholds = np.unique(frame_scores[frame_scores > 0])
    neg_video = np.sort(video[~pos])  # a negative alarms at th iff its maximum is >= th
    mtta = tta_r80 = p_at_r80 = tta_fpr = recall_fpr = 0.0
    if thresholds.size:
        detected, lead = lead_times(thresholds)
        n_det = detected.sum(axis=0)
        recall = n_det / n_pos
        tta = lead.sum(axis=0) / n_pos  # mean over ALL positives, misses counting 0
        n_false = _count_at_least(neg_video, thresholds)
        precision = n_det / (n_det + n_false)  # > 0: th is some frame's score
        levels = np.unique(recall[recall > 0])
        if levels.size:
            best = np.array([tta[recall == r].max() for r in levels])  # best lead time at each recall level
            mtta = float(np.mean(best))
            if levels[-1] >= _R80:  # interpolate between operating points, from (0, 0) (never alarm)
                tta_r80 = float(np.interp(_R80, np.concatenate([[0.0], levels]), np.concatenate([[0.0], best])))
        reach = recall >= _R80
        if np.any(reach):
            p_at_r80 = float(precision[reach].max())
        # The false-alarm rate falls as th rises: the first admissible threshold is the lowest. None admissible
        # (the top scores belong to too many negatives): only th = +inf remains, where nothing alarms.
        admissible = np.flatnonzero(n_false / neg_video.size <= opts["fpr"])
        if admissible.size:
            tta_fpr, recall_fpr = float(tta[admissible[0]]), float(recall[admissible[0]])

    det05, lead05 = lead_times(np.array([0.5]))
    alarm05 = video >= 0.5
    tp05 = int(np.sum(alarm05 & pos))
    n_alarm05 = int(np.sum(alarm05))
    suffix = fpr_suffix(opts["fpr"])
    out.update(
        {
            "mtta": mtta,
            "tta_r80": tta_r80,
            "p_at_r80": p_at_r80,
            f"tta_fpr{suffix}": tta_fpr,
            f"recall_fpr{suffix}": recall_fpr,
            "tta05": float(lead05.sum() / n_pos),
            "p05": tp05 / n_alarm05 if n_alarm05 else 0.0,
            "r05": tp05 / n_pos,
        }
    )
    out.update(_fixation_distance(data, "corrected"))
    return out
