"""Accident-anticipation metrics under the evaluation protocols of the field, each written out in full.

The same words ("AP", "mTTA", "AUC") mean different things in different repositories (field survey, section 3.4),
so the numbers of one paper cannot be compared with another's. This module computes them under a named protocol:

* ``"corrected"`` (default): this project's definition. Pre-accident frames only, lead times in real seconds
  against each clip's own toa, video-level AP/AUC with scikit-learn, no sample dropped.
* ``"drive2021"``: what the DRIVE reference test (``main_sac.py::test`` with ``metrics/eval_tools.py``) reports,
  quirks included (drive_spec section 11; bugs B8, B22, B23).
* ``"ustring2020"``: ``evaluation()`` of UString (``src/eval_tools.py``), with DSTA's ``evaluation_P_R80``.
* ``"dsa2016"``: ``evaluation()`` of the original DSA-RNN (``accident.py``).

``describe(name)`` returns the written-out definition of a protocol (its docstring); ``PROTOCOLS`` maps each name to
a function with the signature of ``evaluate`` less ``protocol``; ``PROTOCOL_NAMES`` lists the names. All of these are
also importable from ``drive.evaluation`` (``from drive.evaluation import evaluate``), a light import: NumPy and
scikit-learn only.

Inputs (shared by every protocol)
---------------------------------
* ``scores``: accident scores in [0, 1], one per step. Either an (N, T) array, or a sequence of N 1-D arrays when
  the clips have different lengths (for example ``[np.array([...5 steps...]), np.array([...8 steps...])]``). Every
  clip needs at least one step. ``ustring2020`` needs equal lengths unless ``total_seconds`` is given.
* ``labels``: (N,) 0/1 (bool accepted).
* ``toas``: (N,) integer **step index** of the accident frame, -1 (any negative value) for negatives. Never seconds:
  the reference stores float32 seconds and converts back with ``int(toa * fps)``, which is one step low for many
  videos (B9); an integer index has no such problem, so B9 is not reproduced by any protocol. A positive's toa lies
  in [0, T] (toa = T: the accident happens right after the last step).
* ``fps``: steps per second, a float or an (N,) array (per-clip rates). One step is one score: with a frame
  interval of k, pass the camera rate divided by k (B10).
* ``fixations`` / ``gt_fixations``: optional predicted and ground-truth fixation points in pixels, (N, T, 2) arrays
  or sequences of (T_i, 2) arrays as (x, y); ``gt_fixation_mask``: optional (N, T) bool (or sequence of (T_i,)),
  True where the ground truth is valid. Only ``drive2021`` and ``corrected`` define the fixation distance; the
  other protocols validate and ignore them. Distances are in the units of the inputs (DRIVE reports the 640x480
  letterbox input space, about 0.808x image pixels).

Every video is evaluated; nothing is batched or dropped (the reference loaders use ``drop_last=True``, B26).

Output
------
A flat dict of Python ``float``/``int``/``str``, ``json.dumps(..., allow_nan=False)``-able: ``"protocol"``,
``"n_videos"``, ``"n_positives"`` and the protocol's metrics. A metric a protocol does not define is absent (never
NaN). Keys (which protocol reports which is in each protocol's definition):

========================= ===========================================================================
``ap``                    average precision (its definition depends on the protocol)
``auc_video``             ROC AUC over videos
``auc_frame``             ROC AUC over frames, each frame labelled with its video's label
``mtta``                  mean time to accident, seconds
``tta_r80``               time to accident at 80% recall, seconds
``tta_fpr10``             mean lead time at a 10% false-alarm rate over negative clips, seconds (``corrected``;
                          the suffix follows its ``fpr`` option: ``fpr=0.05`` gives ``tta_fpr5``)
``recall_fpr10``          recall at that operating point (``corrected``)
``p_at_r80``              precision at 80% recall
``tta05``                 time to accident at threshold 0.5, seconds (``corrected``)
``p05``, ``r05``          precision and recall at threshold 0.5
``fixation_distance``     mean Euclidean fixation error (present when at least one video has a valid frame)
``n_fixation_videos``     number of videos with at least one valid ground-truth fixation (when fixations given)
========================= ===========================================================================

Bootstrap: with ``bootstrap=B > 0`` every metric ``m`` also gets ``m_ci_low`` / ``m_ci_high``, the 2.5 and 97.5
percentiles (NumPy's linear interpolation) of ``m`` over B resamples of the N videos drawn with replacement from
``numpy.random.default_rng(seed)``. Fixations are resampled with their videos. A resample with a single class is
skipped; ``bootstrap`` (B) and ``bootstrap_skipped`` are reported. A metric absent from a resample (for example
``auc_frame`` when no resampled positive has a scored frame) is summarised over the resamples that have it; a
metric absent from all of them has no interval. A percentile interval need not contain the point estimate of a
biased statistic; for the smooth metrics on a reasonable sample it does.

Bad input raises ``ValueError``: mismatched lengths, labels other than 0/1, a positive without a toa (toa < 0), a
negative with a toa >= 0, a toa beyond its clip, a non-integer toa, scores outside [0, 1] or NaN/infinite, fps
not positive, fixation arrays of the wrong shape, a single class (AUC and AP need both), an unknown protocol or
an option the protocol does not take.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from sklearn.metrics import average_precision_score, roc_auc_score

__all__ = ["PROTOCOLS", "PROTOCOL_NAMES", "corrected", "describe", "drive2021", "dsa2016", "evaluate", "ustring2020"]

Metrics = dict[str, Any]

_COUNT_KEYS = frozenset({"protocol", "n_videos", "n_positives", "n_fixation_videos"})
_R80 = 0.8


# --------------------------------------------------------------------------------------------------------------
# Validated input
# --------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Clips:
    """Validated input: one float64 score array per clip plus per-clip labels, toas and rates."""

    scores: tuple[np.ndarray, ...]
    labels: np.ndarray  # (N,) int64, 0/1
    toas: np.ndarray  # (N,) int64, step index, < 0 for negatives
    fps: np.ndarray  # (N,) float64, > 0
    fixations: tuple[np.ndarray, ...] | None = None  # (T_i, 2) each
    gt_fixations: tuple[np.ndarray, ...] | None = None  # (T_i, 2) each
    gt_mask: tuple[np.ndarray, ...] | None = None  # (T_i,) bool each

    @property
    def n(self) -> int:
        return len(self.scores)

    @property
    def lengths(self) -> np.ndarray:
        return np.array([s.size for s in self.scores], dtype=np.int64)

    @property
    def positive(self) -> np.ndarray:
        return self.labels == 1

    def take(self, idx: np.ndarray) -> _Clips:
        """The clips at ``idx`` (repeats allowed), with everything that belongs to them."""

        def pick(seq: tuple[np.ndarray, ...] | None) -> tuple[np.ndarray, ...] | None:
            return None if seq is None else tuple(seq[i] for i in idx)

        return _Clips(
            scores=tuple(self.scores[i] for i in idx),
            labels=self.labels[idx],
            toas=self.toas[idx],
            fps=self.fps[idx],
            fixations=pick(self.fixations),
            gt_fixations=pick(self.gt_fixations),
            gt_mask=pick(self.gt_mask),
        )


def _numeric(arr: np.ndarray, name: str) -> np.ndarray:
    if arr.dtype == np.bool_:
        return arr.astype(np.float64)
    if not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
        raise ValueError(f"{name} must be real numbers, got dtype {arr.dtype}")
    return arr.astype(np.float64, copy=False)


def _as_clip_list(x: Any, name: str) -> list[np.ndarray]:
    """An (N, T, ...) array or a sequence of per-clip arrays as a list of per-clip arrays."""
    if isinstance(x, np.ndarray):
        if x.ndim == 0:
            raise ValueError(f"{name} must be an array with one row per clip or a sequence of per-clip arrays")
        return [np.asarray(row) for row in x]
    if isinstance(x, (str, bytes)) or not isinstance(x, Sequence):
        raise ValueError(f"{name} must be an array with one row per clip or a sequence of per-clip arrays")
    try:
        return [np.asarray(row) for row in x]
    except (TypeError, ValueError) as exc:  # pragma: no cover - ragged nested objects NumPy refuses
        raise ValueError(f"{name}: cannot read clip arrays ({exc})") from exc


def _prepare_scores(scores: Any) -> tuple[np.ndarray, ...]:
    rows = _as_clip_list(scores, "scores")
    if not rows:
        raise ValueError("scores is empty: at least one clip is needed")
    out = []
    for i, row in enumerate(rows):
        if row.ndim != 1:
            raise ValueError(f"scores: clip {i} must be 1-D (one score per step), got shape {row.shape}")
        if row.size == 0:
            raise ValueError(f"scores: clip {i} has no step")
        s = _numeric(row, f"scores (clip {i})")
        if not np.all(np.isfinite(s)):
            raise ValueError(f"scores: clip {i} contains NaN or infinite values")
        if s.min() < 0.0 or s.max() > 1.0:
            raise ValueError(f"scores: clip {i} has values outside [0, 1] (min {s.min():g}, max {s.max():g})")
        out.append(s)
    return tuple(out)


def _prepare_vector(x: ArrayLike, name: str, n: int) -> np.ndarray:
    arr = np.asarray(x)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D with one value per clip, got shape {arr.shape}")
    if arr.size != n:
        raise ValueError(f"{name} has {arr.size} values but scores has {n} clips")
    return _numeric(arr, name)


def _prepare_points(x: Any, name: str, lengths: np.ndarray) -> tuple[np.ndarray, ...]:
    rows = _as_clip_list(x, name)
    if len(rows) != lengths.size:
        raise ValueError(f"{name} has {len(rows)} clips but scores has {lengths.size}")
    out = []
    for i, (row, t) in enumerate(zip(rows, lengths, strict=True)):
        if row.shape != (t, 2):
            raise ValueError(f"{name}: clip {i} must have shape ({t}, 2) (x, y per step), got {row.shape}")
        p = _numeric(row, f"{name} (clip {i})")
        if not np.all(np.isfinite(p)):
            raise ValueError(f"{name}: clip {i} contains NaN or infinite values")
        out.append(p)
    return tuple(out)


def _prepare_mask(x: Any, lengths: np.ndarray) -> tuple[np.ndarray, ...]:
    rows = _as_clip_list(x, "gt_fixation_mask")
    if len(rows) != lengths.size:
        raise ValueError(f"gt_fixation_mask has {len(rows)} clips but scores has {lengths.size}")
    out = []
    for i, (row, t) in enumerate(zip(rows, lengths, strict=True)):
        if row.shape != (t,):
            raise ValueError(f"gt_fixation_mask: clip {i} must have shape ({t},), got {row.shape}")
        if row.dtype != np.bool_:
            m = _numeric(row, f"gt_fixation_mask (clip {i})")
            if not np.all((m == 0) | (m == 1)):
                raise ValueError(f"gt_fixation_mask: clip {i} must be bool (or 0/1)")
            row = m == 1
        out.append(row)
    return tuple(out)


def _prepare(
    scores: Any,
    labels: ArrayLike,
    toas: ArrayLike,
    fps: ArrayLike,
    fixations: Any = None,
    gt_fixations: Any = None,
    gt_fixation_mask: Any = None,
) -> _Clips:
    clips = _prepare_scores(scores)
    n = len(clips)
    lengths = np.array([c.size for c in clips], dtype=np.int64)

    lab = _prepare_vector(labels, "labels", n)
    if not np.all((lab == 0) | (lab == 1)):
        raise ValueError(f"labels must be 0 or 1, got the values {sorted(set(np.unique(lab).tolist()))}")
    lab_i = lab.astype(np.int64)

    toa = _prepare_vector(toas, "toas", n)
    if not np.all(np.isfinite(toa)) or not np.all(toa == np.round(toa)):
        raise ValueError("toas must be integer step indices of the accident frame (-1 for negatives), not seconds")
    toa_i = toa.astype(np.int64)
    for i in range(n):
        if lab_i[i] == 1 and toa_i[i] < 0:
            raise ValueError(f"clip {i} is positive but has no toa (toa = {toa_i[i]} < 0)")
        if lab_i[i] == 1 and toa_i[i] > lengths[i]:
            raise ValueError(f"clip {i}: toa = {toa_i[i]} is beyond the clip's {lengths[i]} steps")
        if lab_i[i] == 0 and toa_i[i] >= 0:
            raise ValueError(f"clip {i} is negative but has toa = {toa_i[i]}; negatives take toa = -1")
    if lab_i.min() == lab_i.max():
        raise ValueError("the metrics need both positive and negative clips; labels are all " + str(lab_i[0]))

    rate = np.asarray(fps)
    if rate.ndim == 0:
        rate = np.full(n, float(_numeric(rate, "fps")))
    else:
        rate = _prepare_vector(rate, "fps", n)
    if not np.all(np.isfinite(rate)) or np.any(rate <= 0):
        raise ValueError("fps must be positive and finite")

    fix = gt = mask = None
    if fixations is not None or gt_fixations is not None or gt_fixation_mask is not None:
        if fixations is None or gt_fixations is None:
            raise ValueError("the fixation distance needs both fixations and gt_fixations")
        fix = _prepare_points(fixations, "fixations", lengths)
        gt = _prepare_points(gt_fixations, "gt_fixations", lengths)
        if gt_fixation_mask is not None:
            mask = _prepare_mask(gt_fixation_mask, lengths)

    return _Clips(clips, lab_i, toa_i, rate, fix, gt, mask)


def _resolve_options(protocol: str, options: dict[str, Any]) -> dict[str, Any]:
    defaults = _OPTIONS[protocol]
    unknown = sorted(set(options) - set(defaults))
    if unknown:
        accepted = ", ".join(sorted(defaults)) or "none"
        raise ValueError(f"protocol {protocol!r} takes no option {', '.join(unknown)} (accepted: {accepted})")
    opts = {**defaults, **options}
    if "threshold_step" in opts:
        step = opts["threshold_step"]
        if isinstance(step, bool) or not isinstance(step, (int, float)) or not 0 < step < 1:
            raise ValueError(f"threshold_step must be a number in (0, 1), got {step!r}")
    if "total_seconds" in opts and opts["total_seconds"] is not None:
        ts = opts["total_seconds"]
        if isinstance(ts, bool) or not isinstance(ts, (int, float)) or not (math.isfinite(ts) and ts > 0):
            raise ValueError(f"total_seconds must be a positive number, got {ts!r}")
    if "fpr" in opts:
        fpr = opts["fpr"]
        if isinstance(fpr, bool) or not isinstance(fpr, (int, float)) or not 0 < fpr < 1:
            raise ValueError(f"fpr must be a number in (0, 1) (a fraction of the negative clips), got {fpr!r}")
        opts["fpr"] = float(fpr)
    if "n_frames" in opts:
        nf = opts["n_frames"]
        if isinstance(nf, bool) or not isinstance(nf, (int, np.integer)) or nf < 1:
            raise ValueError(f"n_frames must be a positive integer, got {nf!r}")
    return opts


# --------------------------------------------------------------------------------------------------------------
# Shared pieces
# --------------------------------------------------------------------------------------------------------------


def _first_alarm(clip: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """For each threshold, the first index with ``clip >= threshold``, or -1 where no step reaches it."""
    if clip.size == 0:
        return np.full(thresholds.shape, -1, dtype=np.int64)
    running_max = np.maximum.accumulate(clip)  # non-decreasing, so the first index >= th is a binary search
    idx = np.searchsorted(running_max, thresholds, side="left").astype(np.int64)
    idx[idx == clip.size] = -1
    return idx


def _count_at_least(sorted_values: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """How many of ``sorted_values`` are >= each threshold."""
    return sorted_values.size - np.searchsorted(sorted_values, thresholds, side="left")


@dataclass(frozen=True)
class _ReferenceCurve:
    recall: np.ndarray
    precision: np.ndarray
    time: np.ndarray | None
    ap: float


def _reference_curve(
    precision: np.ndarray,
    recall: np.ndarray,
    time: np.ndarray | None,
    *,
    drop_smallest_recall: bool,
    stable: bool = True,
) -> _ReferenceCurve:
    """The unique-recall grouping and trapezoid area shared by DSA-RNN, UString/DSTA and DRIVE.

    Points are sorted by recall. With ``stable`` (drive2021, dsa2016) the sort is stable, so ties stay in threshold
    order (ascending) and the last group's "first element" is the lowest threshold at the largest recall. The
    references call ``np.argsort`` with its default kind, which is not stable and whose tie order NumPy does not
    specify (it depends on the NumPy version and the CPU's SIMD sort); ``stable=False`` makes that very call, so on
    the reference's own array (ustring2020 passes it) the same tied element comes first.

    * Group the points by unique recall (``np.unique(..., return_index=True)`` gives each group's first index).
    * ``drop_smallest_recall`` (DRIVE, B22; UString for its zero rows): remove the smallest unique recall unless it
      is the only one.
    * Every group but the last takes the maximum precision (and time) over its points; the **last** group takes its
      first point's values only (B22; the same code in UString and DSA-RNN).
    * AP = P_0 * R_0 (if R_0 != 0) + sum over i >= 1 of (P_{i-1} + P_i) / 2 * (R_i - R_{i-1}); no extension to R = 1.
    """
    order = np.argsort(recall, kind="stable") if stable else np.argsort(recall)  # the references' default kind
    p, r = precision[order], recall[order]
    t = None if time is None else time[order]
    _, first = np.unique(r, return_index=True)
    if drop_smallest_recall and first.size > 1:
        first = first[1:]  # B22: the smallest unique recall is dropped even when it is not zero
    gp = np.empty(first.size)
    gt = None if t is None else np.empty(first.size)
    for k in range(first.size - 1):
        gp[k] = p[first[k] : first[k + 1]].max()
        if gt is not None and t is not None:
            gt[k] = t[first[k] : first[k + 1]].max()
    gp[-1] = p[first[-1]]  # B22: the last group takes its first point, not its maximum
    if gt is not None and t is not None:
        gt[-1] = t[first[-1]]
    gr = r[first]
    ap = float(gp[0] * gr[0]) if gr[0] != 0 else 0.0
    ap += float(np.sum((gp[1:] + gp[:-1]) / 2.0 * np.diff(gr)))  # trapezoids, curve not extended to R = 1
    return _ReferenceCurve(recall=gr, precision=gp, time=gt, ap=ap)


def fpr_suffix(fpr: float) -> str:
    """The key suffix of a false-alarm rate, in percent: 0.1 -> ``"10"``, 0.05 -> ``"5"``, 0.025 -> ``"2_5"``."""
    return format(round(100.0 * float(fpr), 8), ".10g").replace(".", "_")  # 100 * 0.07 = 7.000000000000001


def _nearest_to_r80(recall: np.ndarray) -> int:
    """Index of the recall nearest 0.8 (``argmin |R - 0.8|``, the first one on a tie), as UString and DSA-RNN."""
    return int(np.argmin(np.abs(recall - _R80)))


def _fixation_distance(data: _Clips, rule: str) -> Metrics:
    """Mean over videos of the mean Euclidean distance over the valid frames; videos without one are skipped."""
    if data.fixations is None or data.gt_fixations is None:
        return {}
    per_video = []
    for i in range(data.n):
        pred, gt = data.fixations[i], data.gt_fixations[i]
        mask = None if data.gt_mask is None else data.gt_mask[i]
        if rule == "drive2021":
            valid = gt[:, 0] > 0  # the reference checks only x > 0; a given mask restricts it further
            if mask is not None:
                valid &= mask
        elif mask is not None:
            valid = mask  # corrected: the mask decides alone
        else:
            valid = ~((gt[:, 0] == 0) & (gt[:, 1] == 0))  # (0, 0) is "no fixation"; both coordinates checked
        if np.any(valid):
            per_video.append(float(np.mean(np.linalg.norm(pred[valid] - gt[valid], axis=1))))
    out: Metrics = {"n_fixation_videos": len(per_video)}
    if per_video:  # the reference returns NaN when no video has a valid frame; the key is left out instead
        out["fixation_distance"] = float(np.mean(per_video))
    return out


# --------------------------------------------------------------------------------------------------------------
# drive2021
# --------------------------------------------------------------------------------------------------------------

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


# --------------------------------------------------------------------------------------------------------------
# ustring2020
# --------------------------------------------------------------------------------------------------------------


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
        return {"ap": 0.0, "mtta": 0.0, "tta_r80": 0.0, "p_at_r80": 0.0}
    n_pos = int(pos.sum())
    precision = tp[kept] / predicted[kept]
    recall = tp[kept] / n_pos  # can exceed 1 when negatives count as TPs (th = 0)
    time = 1.0 - rel[kept] / tp[kept]  # 1 - mean_i(t_i / toa_i): relative to each clip's own toa

    # The reference writes the kept points, in threshold order, into zero-initialised arrays with one row per
    # evaluated frame, sorts them with np.argsort's default (unstable) kind and drops the first unique recall, i.e.
    # the zero rows (every kept point has recall > 0). The tie order of that sort decides which point the last
    # group takes, so the same array is rebuilt and the same call made. When there are not more frames than kept
    # points the reference fails or drops a real point; there the points are used as they are, ordered stably.
    n_frames = int(sum(e.size for e in evaluated))
    n_kept = precision.size
    if n_kept < n_frames:

        def rows(values: np.ndarray) -> np.ndarray:
            out = np.zeros(n_frames)
            out[:n_kept] = values
            return out

        curve = _reference_curve(rows(precision), rows(recall), rows(time), drop_smallest_recall=True, stable=False)
    else:
        curve = _reference_curve(precision, recall, time, drop_smallest_recall=False)
    assert curve.time is not None
    mtta = float(np.mean(curve.time)) * total_seconds  # mean over unique recalls, times the clip length
    tta_r80 = float(curve.time[_nearest_to_r80(curve.recall)]) * total_seconds
    reach = np.flatnonzero(curve.recall >= _R80)  # DSTA: precision at the FIRST unique recall >= 0.8
    p_at_r80 = float(curve.precision[reach[0]]) if reach.size else 0.0
    return {"ap": curve.ap, "mtta": mtta, "tta_r80": tta_r80, "p_at_r80": p_at_r80}


# --------------------------------------------------------------------------------------------------------------
# dsa2016
# --------------------------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------------------------
# corrected
# --------------------------------------------------------------------------------------------------------------


def _corrected(data: _Clips, opts: dict[str, Any]) -> Metrics:
    pos = data.positive
    n_pos = int(pos.sum())
    # Scored frames: a positive's frames strictly before toa; a negative's frames, all of them.
    scored = [s[:t] if y == 1 else s for s, y, t in zip(data.scores, data.labels, data.toas, strict=True)]
    video = np.array([float(e.max()) if e.size else 0.0 for e in scored])  # toa = 0: no frame, video score 0

    out: Metrics = {
        "ap": float(average_precision_score(data.labels, video)),
        "auc_video": float(roc_auc_score(data.labels, video)),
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


# --------------------------------------------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------------------------------------------

_IMPLS: dict[str, Callable[[_Clips, dict[str, Any]], Metrics]] = {
    "corrected": _corrected,
    "drive2021": _drive2021,
    "ustring2020": _ustring2020,
    "dsa2016": _dsa2016,
}

_OPTIONS: dict[str, dict[str, Any]] = {
    "corrected": {"fpr": 0.1},
    "drive2021": {},
    "ustring2020": {"threshold_step": 0.001, "total_seconds": None},
    "dsa2016": {"n_frames": 90, "total_seconds": 5.0},
}


def _bootstrap(protocol: str, data: _Clips, opts: dict[str, Any], point: Metrics, b: int, seed: int) -> Metrics:
    impl = _IMPLS[protocol]
    keys = [k for k in point if k not in _COUNT_KEYS]
    samples: dict[str, list[float]] = {k: [] for k in keys}
    rng = np.random.default_rng(seed)
    skipped = 0
    for _ in range(b):
        idx = rng.integers(0, data.n, size=data.n)
        labels = data.labels[idx]
        if labels.min() == labels.max():
            skipped += 1
            continue
        metrics = impl(data.take(idx), opts)
        for k in keys:
            if k in metrics:
                samples[k].append(float(metrics[k]))
    out: Metrics = {}
    for k in keys:
        if samples[k]:
            lo, hi = np.percentile(np.asarray(samples[k]), [2.5, 97.5])
            out[f"{k}_ci_low"] = float(lo)
            out[f"{k}_ci_high"] = float(hi)
    out["bootstrap"] = b
    out["bootstrap_skipped"] = skipped
    return out


def evaluate(
    scores: Any,
    labels: ArrayLike,
    toas: ArrayLike,
    fps: ArrayLike,
    protocol: str = "corrected",
    fixations: Any = None,
    gt_fixations: Any = None,
    gt_fixation_mask: Any = None,
    bootstrap: int = 0,
    seed: int = 0,
    **options: Any,
) -> Metrics:
    """Accident-anticipation (and fixation) metrics of N scored clips under a named protocol.

    Args:
        scores: (N, T) scores in [0, 1], or a sequence of N 1-D arrays for clips of different lengths.
        labels: (N,) 0/1.
        toas: (N,) integer step index of the accident frame; -1 for negatives. Never seconds.
        fps: steps per second, a float or an (N,) array.
        protocol: ``"corrected"`` (default), ``"drive2021"``, ``"ustring2020"`` or ``"dsa2016"``; see ``describe``.
        fixations, gt_fixations: optional (N, T, 2) (or per-clip (T_i, 2)) predicted and ground-truth points.
        gt_fixation_mask: optional (N, T) bool (or per-clip (T_i,)), True where the ground truth is valid.
        bootstrap: number B of bootstrap resamples of the videos (0: none).
        seed: seed of ``numpy.random.default_rng`` for the resamples.
        **options: protocol options (``corrected``: ``fpr``; ``ustring2020``: ``threshold_step``,
            ``total_seconds``; ``dsa2016``: ``n_frames``, ``total_seconds``); any other name raises ``ValueError``.

    Returns:
        A flat, JSON-serialisable dict (no NaN): ``protocol``, ``n_videos``, ``n_positives`` and the protocol's
        metrics; with ``bootstrap > 0`` also ``<metric>_ci_low`` / ``<metric>_ci_high``, ``bootstrap`` and
        ``bootstrap_skipped``.

    Raises:
        ValueError: bad input (see the module docstring) or an unknown protocol or option.
    """
    if protocol not in _IMPLS:
        raise ValueError(f"unknown protocol {protocol!r}; choose one of {', '.join(sorted(_IMPLS))}")
    if isinstance(bootstrap, bool) or not isinstance(bootstrap, (int, np.integer)) or bootstrap < 0:
        raise ValueError(f"bootstrap must be a non-negative integer, got {bootstrap!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    opts = _resolve_options(protocol, options)
    data = _prepare(scores, labels, toas, fps, fixations, gt_fixations, gt_fixation_mask)
    point = _IMPLS[protocol](data, opts)
    result: Metrics = {"protocol": protocol, "n_videos": data.n, "n_positives": int(data.positive.sum()), **point}
    if bootstrap > 0:
        result.update(_bootstrap(protocol, data, opts, point, int(bootstrap), int(seed)))
    return result


def _protocol_function(name: str, doc: str) -> Callable[..., Metrics]:
    """The public function of one protocol: ``evaluate`` with ``protocol`` fixed and the definition as docstring."""

    def run(scores: Any, labels: ArrayLike, toas: ArrayLike, fps: ArrayLike, fixations: Any = None,
            gt_fixations: Any = None, gt_fixation_mask: Any = None, bootstrap: int = 0, seed: int = 0,
            **options: Any) -> Metrics:
        return evaluate(scores, labels, toas, fps, name, fixations, gt_fixations, gt_fixation_mask, bootstrap,
                        seed, **options)

    run.__name__ = run.__qualname__ = name
    run.__doc__ = doc
    return run


corrected = _protocol_function(
    "corrected",
    """Protocol "corrected": anticipation measured on pre-accident frames, lead times in real seconds.

    Frames. A positive is scored on its frames strictly before toa (steps 0 .. toa-1); a negative on all its frames.
    Nothing after the accident is ever looked at, so an alarm at or after toa is a miss. Clips may have different
    lengths and rates (per-clip fps). Every video counts; none is dropped.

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
    alarms first. Option: ``fpr`` (default 0.1).
    """,
)


drive2021 = _protocol_function(
    "drive2021",
    """Protocol "drive2021": what the DRIVE reference test (main_sac.py::test) reports, quirks included.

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
    """,
)


ustring2020 = _protocol_function(
    "ustring2020",
    """Protocol "ustring2020": ``evaluation()`` of UString/DSTA (``src/eval_tools.py``) plus DSTA's P@R80.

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
      is depends on NumPy's sort (its version and the CPU's SIMD sort). The same call is made on the same array,
      so the numbers are the reference's on the same NumPy and machine (and vary across them as the reference's
      do). AP = P_0 R_0 + trapezoids, not extended to R = 1.
    * ``ap``: that area. ``mtta``: mean Time over the unique-recall points times total_seconds (the whole clip
      length, not toa/fps: the survey's scale error). ``tta_r80``: Time at the recall nearest 0.8 (argmin
      |R - 0.8|, the lower recall on a tie, no interpolation) times total_seconds. ``p_at_r80`` (DSTA
      ``evaluation_P_R80``): P at the **first** unique recall >= 0.8.

    Choices where the code leaves the outcome open or fails, documented here:

    * The dropped first unique recall is meant to be the zero rows, and on real datasets there are always zero
      rows left. When no row is left, i.e. at least as many thresholds are kept as there are evaluated frames (tiny
      dumps only), the reference fails (IndexError, more thresholds than frames) or drops its smallest real recall
      (exactly as many); this module then keeps every point and sorts them stably, so the last group takes its
      lowest threshold.
    * A positive with toa = 0 makes the reference's ``np.min`` of an empty slice fail; here it just has no frame.
    * ``p_at_r80`` is 0 when no recall reaches 0.8 (DSTA raises IndexError). If no threshold is kept at all
      (impossible with both classes present), every metric is 0.
    * Options: ``threshold_step`` (default 0.001), ``total_seconds`` (default T / fps).
    """,
)


dsa2016 = _protocol_function(
    "dsa2016",
    """Protocol "dsa2016": ``evaluation()`` of the original DSA-RNN (smallcorgi/Anticipating-Accidents).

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
    """,
)


PROTOCOLS: dict[str, Callable[..., Metrics]] = {
    "corrected": corrected,
    "drive2021": drive2021,
    "ustring2020": ustring2020,
    "dsa2016": dsa2016,
}
"""Protocol name -> function with the signature of ``evaluate`` less ``protocol``."""

PROTOCOL_NAMES: tuple[str, ...] = tuple(PROTOCOLS)
"""The protocol names, the default (``"corrected"``) first."""


def describe(protocol: str) -> str:
    """The written-out definition of ``protocol`` (its function's docstring), for the docs."""
    if protocol not in PROTOCOLS:
        raise ValueError(f"unknown protocol {protocol!r}; choose one of {', '.join(sorted(PROTOCOLS))}")
    return inspect.cleandoc(PROTOCOLS[protocol].__doc__ or "")
