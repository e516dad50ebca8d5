"""What every protocol shares: the validated input (:class:`_Clips`), the options each protocol takes, the
threshold sweeps and the fixation distance."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .introsort import classic_argsort

Metrics = dict[str, Any]

_COUNT_KEYS = frozenset({"protocol", "n_videos", "n_positives", "n_fixation_videos", "n_negative_tps"})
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
    ends: np.ndarray | None = None  # (N,) int64: ``corrected``'s matched windows, once fixed on the whole set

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
            ends=None if self.ends is None else self.ends[idx],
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
    if "negatives" in opts and opts["negatives"] not in NEGATIVE_WINDOWS:
        raise ValueError(f"negatives must be one of {', '.join(NEGATIVE_WINDOWS)}, got {opts['negatives']!r}")
    if "fpr" in opts:
        fpr = opts["fpr"]
        if isinstance(fpr, bool) or not isinstance(fpr, (int, float)) or not 0 < fpr < 1:
            raise ValueError(f"fpr must be a number in (0, 1) (a fraction of the negative clips), got {fpr!r}")
        opts["fpr"] = float(fpr)
    if "argsort" in opts and opts["argsort"] not in ARGSORT_CHOICES:
        raise ValueError(f"argsort must be one of {', '.join(map(repr, ARGSORT_CHOICES))}, got {opts['argsort']!r}")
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
    sort: str = "stable",
) -> _ReferenceCurve:
    """The unique-recall grouping and trapezoid area shared by DSA-RNN, UString/DSTA and DRIVE.

    Points are sorted by recall, and ``sort`` says how ties are ordered, which decides the last group's "first
    element" (below). The references call ``np.argsort`` with its default kind, which is not stable:

    * ``"stable"``: ties stay in the order given (threshold order); drive2021, whose 11 points NumPy's classic sort
      orders by insertion sort, which is stable.
    * ``"introsort"``: NumPy's classic introsort (:func:`.introsort.classic_argsort`), the order the references'
      NumPy (1.16, no SIMD sort) gave, on any machine.
    * ``"numpy"``: this process's ``np.argsort`` (default kind), whose tie order depends on the NumPy version and
      on the CPU (NumPy 2.x sorts with AVX2 / AVX-512 where it finds them).

    * Group the points by unique recall (``np.unique(..., return_index=True)`` gives each group's first index).
    * ``drop_smallest_recall`` (DRIVE, B22; UString for its zero rows): remove the smallest unique recall unless it
      is the only one.
    * Every group but the last takes the maximum precision (and time) over its points; the **last** group takes its
      first point's values only (B22; the same code in UString and DSA-RNN).
    * AP = P_0 * R_0 (if R_0 != 0) + sum over i >= 1 of (P_{i-1} + P_i) / 2 * (R_i - R_{i-1}); no extension to R = 1.
    """
    if sort == "stable":
        order = np.argsort(recall, kind="stable")
    elif sort == "introsort":
        order = classic_argsort(recall)
    elif sort == "numpy":
        order = np.argsort(recall)  # the default kind, as the references call it, on this NumPy and CPU
    else:  # pragma: no cover - the options are validated before
        raise ValueError(f"unknown sort {sort!r}")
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



#: How ``corrected`` scores a negative clip: all of it, or a window matched to the positives' pre-accident lengths.
NEGATIVE_WINDOWS = ("whole", "matched")

#: How ``ustring2020`` and ``dsa2016`` order the tied recalls of their reference's unstable ``np.argsort``: NumPy's
#: classic introsort, ported (the published environment's order, on any machine), or this process's ``np.argsort``.
ARGSORT_CHOICES = ("introsort", "numpy")

_OPTIONS: dict[str, dict[str, Any]] = {
    "corrected": {"fpr": 0.1, "negatives": "matched"},
    "drive2021": {},
    "ustring2020": {"threshold_step": 0.001, "total_seconds": None, "argsort": "introsort"},
    "dsa2016": {"n_frames": 90, "total_seconds": 5.0, "argsort": "introsort"},
}
