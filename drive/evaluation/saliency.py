"""Saliency-map metrics with the definitions of the MIT/Tübingen saliency benchmark.

The reference is the MATLAB code of the MIT saliency benchmark (cvzoya/saliency, ``code_forMetrics``). Every
metric takes the prediction first and the ground truth second, both 2-D arrays of shape (H, W) and of the same
shape: resizing a prediction to the ground-truth resolution is the caller's job (the MATLAB code calls
``imresize`` itself; this module refuses mismatched shapes instead). Inputs are converted to float64.

Definitions (``P`` = prediction, ``G`` = continuous ground-truth map, ``F`` = binary fixation map):

* ``sim``: min-max normalise each map to [0, 1], divide each by its sum, return ``sum(min(P, G))``. Range [0, 1].
* ``cc``: Pearson correlation of the z-scored maps (MATLAB ``corr2``). Range [-1, 1].
* ``kld``: ``P = P / sum(P)``, ``Q = G / sum(G)``, ``sum(Q * log(eps + Q / (P + eps)))`` with
  ``eps = 2.220446049250313e-16`` (MATLAB ``eps``). The ground truth is the reference distribution. Lower is better.
* ``nss``: z-score ``P`` with the sample std (MATLAB ``std``, ddof=1) and average it over the pixels where ``F``
  is set.
* ``auc_judd``: optionally add ``uniform[0, 1) * 1e-7`` to ``P``, min-max normalise, use the map values at the
  fixated pixels, sorted descending, as thresholds; ``TPR_i = i / N_fix``,
  ``FPR_i = (#{pixels >= threshold_i} - i) / (N_pix - N_fix)``; add (0, 0) and (1, 1); trapezoid area.

Degenerate inputs never give a silent number:

* mismatched shapes, non-2-D maps, empty maps and NaN or infinite values raise ``ValueError``;
* a ground-truth map that is all zero raises ``ValueError`` (``sim``, ``cc``, ``kld``);
* an empty fixation map raises ``ValueError`` (``nss``, ``auc_judd``; the MATLAB code returns NaN), a fixation
  map that is not binary (bool, or only the values 0 and 1) raises ``ValueError``;
* a constant map has no z-score or min-max normalisation, and the result is NaN, as in the MATLAB code: ``cc``
  when either map is constant, ``nss`` for a constant prediction, ``sim`` for a constant non-zero map,
  ``auc_judd`` for a constant prediction when ``jitter=False``. Each docstring says which case applies.

Differences from other Python ports (see the field survey, section 6.3):

* pysaliency ``SIM`` does not min-max normalise (it only shifts maps whose minimum is negative), so it differs
  from ``sim`` whenever a map's minimum is above 0. pysaliency ``NSS`` uses the population std (ddof=0) and returns
  one value per fixation rather than their mean. pysaliency ``CC`` returns 0.0 when only the prediction is
  constant; ``cc`` returns NaN.
* DRIVE's copy of pysaliency (``metrics/saliency/metrics.py``) computes ``MIT_KLDiv`` with ``minimum_value=1e-6``:
  1e-6 is added to every pixel of both maps before normalising, which lowers the KLD of maps that contain zeros.
  ``kld(..., minimum_value=1e-6)`` reproduces it; only ``minimum_value=0`` is the benchmark KLD. pysaliency and
  DRIVE shift negative maps by their minimum before the KLD; ``kld`` raises ``ValueError`` on negative values.
* The tarunsharma1 port rounds the ROC points of AUC-Judd to 4 decimals and uses only unique threshold values;
  ``auc_judd`` keeps every fixation value and does not round, as the MATLAB code does.
* Averaging: DRIVE averages over all (video, frame) entries; ``saliency_scores`` reports both the mean over
  frames and the mean of per-video means.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "MATLAB_EPS",
    "auc_judd",
    "cc",
    "fixation_map_from_points",
    "kld",
    "nss",
    "saliency_scores",
    "sim",
]

MATLAB_EPS: float = 2.220446049250313e-16
"""MATLAB ``eps`` (the float64 machine epsilon), the regulariser of the benchmark KLD."""

_JITTER_SCALE: float = 1e-7
_METRICS: tuple[str, ...] = ("sim", "cc", "kld", "nss", "auc_judd")


# --------------------------------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------------------------------


def _as_map(x: ArrayLike, name: str, metric: str) -> np.ndarray:
    """Return ``x`` as a finite, non-empty 2-D float64 array or raise ``ValueError``."""
    arr = np.asarray(x)
    if arr.ndim != 2:
        raise ValueError(f"{metric}: {name} must be a 2-D (H, W) map, got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"{metric}: {name} is empty (shape {arr.shape})")
    if arr.dtype == np.bool_:
        arr = arr.astype(np.float64)
    if not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
        raise ValueError(f"{metric}: {name} must be real-valued, got dtype {arr.dtype}")
    arr = arr.astype(np.float64, copy=False)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{metric}: {name} contains NaN or infinite values")
    return arr


def _check_same_shape(a: np.ndarray, b: np.ndarray, name_a: str, name_b: str, metric: str) -> None:
    if a.shape != b.shape:
        raise ValueError(
            f"{metric}: {name_a} has shape {a.shape} but {name_b} has shape {b.shape}; resize the prediction to the "
            "ground-truth resolution first"
        )


def _pair(pred: ArrayLike, gt: ArrayLike, metric: str) -> tuple[np.ndarray, np.ndarray]:
    """Validate a (prediction, continuous ground truth) pair."""
    p = _as_map(pred, "pred", metric)
    g = _as_map(gt, "gt", metric)
    _check_same_shape(p, g, "pred", "gt", metric)
    if not np.any(g):
        raise ValueError(f"{metric}: the ground-truth map is all zero")
    return p, g


def _as_fixation_map(fixation_map: ArrayLike, metric: str) -> np.ndarray:
    """Return a binary fixation map as a bool array or raise ``ValueError``."""
    arr = np.asarray(fixation_map)
    if arr.ndim != 2:
        raise ValueError(f"{metric}: fixation_map must be a 2-D (H, W) map, got shape {arr.shape}")
    if arr.dtype == np.bool_:
        return arr
    if not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
        raise ValueError(f"{metric}: fixation_map must be bool or numeric 0/1, got dtype {arr.dtype}")
    if not np.all((arr == 0) | (arr == 1)):
        raise ValueError(
            f"{metric}: fixation_map must be binary (bool, or only the values 0 and 1); for a continuous "
            "fixation density use sim, cc or kld"
        )
    return arr == 1


def _pred_and_fixations(pred: ArrayLike, fixation_map: ArrayLike, metric: str) -> tuple[np.ndarray, np.ndarray]:
    p = _as_map(pred, "pred", metric)
    f = _as_fixation_map(fixation_map, metric)
    _check_same_shape(p, f, "pred", "fixation_map", metric)
    if not np.any(f):
        raise ValueError(f"{metric}: the fixation map has no fixated pixel")
    return p, f


def _minmax_density(m: np.ndarray) -> np.ndarray:
    """Min-max normalise to [0, 1], then divide by the sum (the SIM normalisation); a zero map stays zero.

    A constant non-zero map has no min-max normalisation; the caller handles that case before calling.
    """
    if not np.any(m):
        return m
    lo, hi = m.min(), m.max()
    out = (m - lo) / (hi - lo)
    return out / out.sum()


# --------------------------------------------------------------------------------------------------------------
# Metrics
# --------------------------------------------------------------------------------------------------------------


def sim(pred: ArrayLike, gt: ArrayLike) -> float:
    """Similarity (histogram intersection) of a predicted and a ground-truth saliency map, as in MIT ``similarity.m``.

    Definition: min-max normalise each map to [0, 1], divide each by its sum, and return the sum of the
    element-wise minimum. 1 means identical distributions, 0 disjoint support. Higher is better.

    Args:
        pred: predicted saliency map, shape (H, W), real values.
        gt: ground-truth saliency (fixation density) map, shape (H, W), same shape as ``pred``.

    Returns:
        The similarity in [0, 1] as a float. An all-zero ``pred`` stays all zero (as in the MATLAB code) and gives
        0.0. A constant non-zero map (``pred`` or ``gt``) cannot be min-max normalised and gives NaN, as in the
        MATLAB code.

    Raises:
        ValueError: mismatched shapes, a non-2-D or empty map, NaN or infinite values, or an all-zero ``gt``.
    """
    p, g = _pair(pred, gt, "sim")
    for m in (p, g):
        if np.any(m) and m.min() == m.max():
            return float("nan")
    return float(np.minimum(_minmax_density(p), _minmax_density(g)).sum())


def cc(pred: ArrayLike, gt: ArrayLike) -> float:
    """Linear correlation coefficient of a predicted and a ground-truth saliency map, as in MIT ``CC.m``.

    Definition: the Pearson correlation (MATLAB ``corr2``) of the two z-scored maps,
    ``sum(a * b) / sqrt(sum(a**2) * sum(b**2))`` with ``a``, ``b`` the centred maps. The MATLAB code z-scores with
    the sample std (ddof=1); the correlation does not depend on that choice, and this function computes it from
    the centred maps directly. Symmetric in its arguments. Range [-1, 1], higher is better.

    Args:
        pred: predicted saliency map, shape (H, W), real values.
        gt: ground-truth saliency map, shape (H, W), same shape as ``pred``.

    Returns:
        The correlation as a float, or NaN when either map is constant (its z-score is 0/0, and MATLAB returns NaN).

    Raises:
        ValueError: mismatched shapes, a non-2-D or empty map, NaN or infinite values, or an all-zero ``gt``.
    """
    p, g = _pair(pred, gt, "cc")
    if p.min() == p.max() or g.min() == g.max():
        return float("nan")
    a = p - p.mean()
    b = g - g.mean()
    # Scale each map first so that the squared sums cannot overflow or underflow for extreme value ranges.
    a = a / np.abs(a).max()
    b = b / np.abs(b).max()
    r = float((a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum()))
    return float(np.clip(r, -1.0, 1.0))


def kld(pred: ArrayLike, gt: ArrayLike, *, minimum_value: float = 0.0) -> float:
    """Kullback-Leibler divergence of the ground truth from the prediction, as in MIT ``KLdiv.m``.

    Definition: ``P = pred / sum(pred)``, ``Q = gt / sum(gt)``, ``KL = sum(Q * log(eps + Q / (P + eps)))`` with
    ``eps = 2.220446049250313e-16`` (MATLAB ``eps``). ``Q`` (the ground truth) is the reference distribution, so the
    argument order matters: ``kld(a, b) != kld(b, a)`` in general. Lower is better; 0 for identical distributions.

    Args:
        pred: predicted saliency map, shape (H, W), non-negative.
        gt: ground-truth saliency (fixation density) map, shape (H, W), non-negative, same shape as ``pred``.
        minimum_value: when > 0, added to every pixel of both maps before normalising. ``minimum_value=1e-6``
            reproduces DRIVE's copy of pysaliency ``MIT_KLDiv``, which gives a lower KLD for maps containing zeros.
            Only the default 0 is the benchmark KLD.

    Returns:
        The divergence as a float (>= 0 up to rounding). An all-zero ``pred`` stays all zero (as in the MATLAB code)
        and gives the large finite value ``sum(Q * log(eps + Q / eps))`` when ``minimum_value=0``.

    Raises:
        ValueError: mismatched shapes, a non-2-D or empty map, NaN or infinite values, negative values in either map,
            an all-zero ``gt``, or a negative or non-finite ``minimum_value``.
    """
    if not np.isfinite(minimum_value) or minimum_value < 0:
        raise ValueError(f"kld: minimum_value must be a finite number >= 0, got {minimum_value}")
    p, g = _pair(pred, gt, "kld")
    for name, m in (("pred", p), ("gt", g)):
        if m.min() < 0:
            raise ValueError(f"kld: {name} has negative values (min {m.min()}); KLD needs non-negative maps")
    if minimum_value > 0:
        p = p + minimum_value
        g = g + minimum_value
    if np.any(p):
        p = p / p.sum()
    q = g / g.sum()
    return float((q * np.log(MATLAB_EPS + q / (p + MATLAB_EPS))).sum())


def nss(pred: ArrayLike, fixation_map: ArrayLike) -> float:
    """Normalised scanpath saliency of a prediction at binary fixations, as in MIT ``NSS.m``.

    Definition: z-score the prediction with its mean and sample std (MATLAB ``std``, ddof=1) and return the mean of
    the z-scored map over the fixated pixels. Higher is better; 0 is chance.

    Args:
        pred: predicted saliency map, shape (H, W), real values.
        fixation_map: binary fixation map, shape (H, W), bool or values in {0, 1}; True/1 marks a fixated pixel.

    Returns:
        The NSS as a float, or NaN for a constant ``pred`` (std 0, MATLAB gives 0/0 = NaN).

    Raises:
        ValueError: mismatched shapes, a non-2-D or empty map, NaN or infinite values, a non-binary fixation map,
            or a fixation map without any fixated pixel (the MATLAB code would return NaN).
    """
    p, f = _pred_and_fixations(pred, fixation_map, "nss")
    if p.min() == p.max():
        return float("nan")
    z = (p - p.mean()) / p.std(ddof=1)
    return float(z[f].mean())


def _as_generator(rng: np.random.Generator | int | None) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    return np.random.default_rng(0 if rng is None else rng)


def auc_judd(
    pred: ArrayLike,
    fixation_map: ArrayLike,
    jitter: bool = True,
    rng: np.random.Generator | int | None = None,
) -> float:
    """AUC-Judd of a prediction at binary fixations, as in MIT ``AUC_Judd.m``.

    Definition: if ``jitter``, add ``uniform[0, 1) * 1e-7`` to every pixel (to break ties in flat regions); min-max
    normalise; the thresholds are the map values at the ``N_fix`` fixated pixels, sorted descending; for the i-th
    threshold ``TPR = i / N_fix`` and ``FPR = (#{pixels >= threshold} - i) / (N_pix - N_fix)``; the points (0, 0)
    and (1, 1) are added and the area under the (FPR, TPR) curve is taken with the trapezoid rule. Range [0, 1],
    0.5 is chance, higher is better.

    Because only the fixated values are thresholds, the curve joins consecutive fixations with chords, so the value
    exceeds the exact ROC AUC by ``FPR_last / (2 * N_fix)`` when there are no ties; the two agree closely only for
    many fixations. Without jitter, ties are counted exactly as the MATLAB code counts them. The jitter is absolute
    (1e-7 before normalising), so a prediction whose values differ by less than ~1e-7 is reordered by the noise.

    Args:
        pred: predicted saliency map, shape (H, W), real values.
        fixation_map: binary fixation map, shape (H, W), bool or values in {0, 1}; True/1 marks a fixated pixel.
        jitter: add the tie-breaking noise (default True, as in the MATLAB code).
        rng: the noise source: a ``numpy.random.Generator`` (used and advanced), an int seed, or None for seed 0, so
            that repeated calls give the same value.

    Returns:
        The area as a float. A constant ``pred`` gives NaN when ``jitter=False`` (its min-max normalisation is 0/0,
        as in MATLAB); with jitter its value is set by the noise alone (about 0.5).

    Raises:
        ValueError: mismatched shapes, a non-2-D or empty map, NaN or infinite values, a non-binary fixation map, a
            fixation map without any fixated pixel (MATLAB returns NaN), or one in which every pixel is fixated (no
            negatives, so the FPR is undefined).
    """
    p, f = _pred_and_fixations(pred, fixation_map, "auc_judd")
    n_pix = p.size
    n_fix = int(f.sum())
    if n_fix == n_pix:
        raise ValueError("auc_judd: every pixel is fixated, so there are no negatives and the FPR is undefined")
    if jitter:
        p = p + _as_generator(rng).random(p.shape) * _JITTER_SCALE
    lo, hi = p.min(), p.max()
    if lo == hi:
        return float("nan")
    s = ((p - lo) / (hi - lo)).ravel()
    thresholds = np.sort(s[f.ravel()])[::-1]
    s_sorted = np.sort(s)
    above = n_pix - np.searchsorted(s_sorted, thresholds, side="left")  # #{pixels >= threshold}
    i = np.arange(1, n_fix + 1)
    tpr = np.concatenate(([0.0], i / n_fix, [1.0]))
    fpr = np.concatenate(([0.0], (above - i) / (n_pix - n_fix), [1.0]))
    return float(np.sum(np.diff(fpr) * (tpr[1:] + tpr[:-1]) / 2.0))


# --------------------------------------------------------------------------------------------------------------
# Fixation maps and dataset-level scores
# --------------------------------------------------------------------------------------------------------------


def fixation_map_from_points(
    points: ArrayLike,
    mask: ArrayLike | None,
    shape: tuple[int, int],
) -> np.ndarray:
    """Binary fixation map from fixation coordinates, for datasets that store points rather than maps.

    Each valid point ``(x, y)`` (x = column, y = row, in pixels) is rounded to the nearest pixel (halves round up,
    ``floor(v + 0.5)``) and clipped into the image, so a point outside the image marks the nearest border pixel.

    Args:
        points: array of shape (N, 2) with the (x, y) pixel coordinates of N fixations; N may be 0.
        mask: bool array of shape (N,) marking the valid points, or None when all are valid. Invalid points may hold
            any value, NaN included.
        shape: the (H, W) of the map.

    Returns:
        A bool array of shape (H, W), True at the fixated pixels (all False when no point is valid).

    Raises:
        ValueError: ``points`` not of shape (N, 2), ``mask`` not a bool array of shape (N,), a non-positive ``shape``,
            or a valid point with a NaN or infinite coordinate.
    """
    h, w = (int(v) for v in shape)
    if h <= 0 or w <= 0:
        raise ValueError(f"fixation_map_from_points: shape must be positive (H, W), got {tuple(shape)}")
    pts = np.asarray(points, dtype=np.float64)
    if pts.size == 0:
        pts = pts.reshape(0, 2)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"fixation_map_from_points: points must have shape (N, 2), got {pts.shape}")
    if mask is not None:
        m = np.asarray(mask)
        if m.dtype != np.bool_ or m.shape != (pts.shape[0],):
            raise ValueError(
                f"fixation_map_from_points: mask must be a bool array of shape ({pts.shape[0]},), got dtype "
                f"{m.dtype} and shape {m.shape}"
            )
        pts = pts[m]
    if not np.all(np.isfinite(pts)):
        raise ValueError("fixation_map_from_points: a valid point has a NaN or infinite coordinate; mask it out")
    out = np.zeros((h, w), dtype=bool)
    cols = np.clip(np.floor(pts[:, 0] + 0.5), 0, w - 1).astype(np.intp)
    rows = np.clip(np.floor(pts[:, 1] + 0.5), 0, h - 1).astype(np.intp)
    out[rows, cols] = True
    return out


def _stack(x: ArrayLike, name: str) -> np.ndarray:
    arr = np.asarray(x)
    if arr.ndim != 3:
        raise ValueError(f"saliency_scores: {name} must have shape (T, H, W), got {arr.shape}")
    return arr


def _mean_or_none(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def saliency_scores(
    preds: ArrayLike,
    gts: ArrayLike,
    fixation_maps: ArrayLike | None = None,
    video_ids: Sequence[Any] | np.ndarray | None = None,
    *,
    kld_minimum_value: float = 0.0,
    seed: int = 0,
) -> dict[str, Any]:
    """Per-frame saliency metrics over a stack of frames, averaged per frame and per video.

    For each frame: ``sim``, ``cc`` and ``kld`` of the prediction against the continuous ground truth and, when
    ``fixation_maps`` is given and the frame has at least one fixated pixel, ``nss`` and ``auc_judd`` (with jitter,
    from one generator seeded with ``seed``, so the result is reproducible). Frames whose ground truth is all zero
    are skipped for every metric and counted. A per-frame NaN (a constant map, see the metric docstrings) is left
    out of that metric's means and counted, so it cannot silently turn the means into NaN.

    Args:
        preds: predictions, shape (T, H, W). A prediction at another resolution must be resized by the caller.
        gts: ground-truth saliency maps, shape (T, H, W), same shape as ``preds``.
        fixation_maps: binary fixation maps, shape (T, H, W) (bool or 0/1), or None to skip NSS and AUC-Judd.
        video_ids: the video of each frame, shape (T,) (any hashable values), or None for no per-video means.
        kld_minimum_value: forwarded to :func:`kld` as ``minimum_value``; only 0 is the benchmark KLD.
        seed: seed of the AUC-Judd jitter.

    Returns:
        A JSON-serialisable dict of plain floats, ints and None, with for each metric ``m`` in
        ``sim, cc, kld, nss, auc_judd``:

        * ``m``: the mean over the frames used (None when no frame was used);
        * ``n_frames_m``: the number of frames used; ``n_nan_m``: frames left out because the metric was NaN;
        * with ``video_ids``: ``m_video_mean``, the mean of the per-video means over the videos with at least one
          used frame (None when there is none), and ``n_videos_m``, the number of those videos;

        and ``n_frames`` (T), ``skipped_empty_gt`` (frames with an all-zero ground truth) and, with ``video_ids``,
        ``n_videos`` (the number of distinct ids).

    Raises:
        ValueError: stacks that are not 3-D or do not have equal shapes, ``video_ids`` of the wrong length, or any
            per-frame ``ValueError`` of the metrics (prefixed with the frame index), e.g. NaN values, a non-binary
            fixation map or, for ``kld``, negative values.
    """
    p_all = _stack(preds, "preds")
    g_all = _stack(gts, "gts")
    if p_all.shape != g_all.shape:
        raise ValueError(f"saliency_scores: preds has shape {p_all.shape} but gts has shape {g_all.shape}")
    n_frames = p_all.shape[0]
    f_all = None
    if fixation_maps is not None:
        f_all = _stack(fixation_maps, "fixation_maps")
        if f_all.shape != p_all.shape:
            raise ValueError(
                f"saliency_scores: fixation_maps has shape {f_all.shape} but preds has shape {p_all.shape}"
            )
    ids: list[Any] | None = None
    if video_ids is not None:
        ids_arr = np.asarray(video_ids)
        if ids_arr.shape != (n_frames,):
            raise ValueError(f"saliency_scores: video_ids must have shape ({n_frames},), got {ids_arr.shape}")
        ids = ids_arr.tolist()

    rng = np.random.default_rng(seed)
    per_frame: dict[str, list[tuple[int, float]]] = {m: [] for m in _METRICS}
    n_nan = dict.fromkeys(_METRICS, 0)
    skipped = 0
    for t in range(n_frames):
        try:
            gt = _as_map(g_all[t], "gt", "saliency_scores")
            if not np.any(gt):
                skipped += 1
                continue
            values = {
                "sim": sim(p_all[t], gt),
                "cc": cc(p_all[t], gt),
                "kld": kld(p_all[t], gt, minimum_value=kld_minimum_value),
            }
            if f_all is not None:
                fix = _as_fixation_map(f_all[t], "saliency_scores")
                if np.any(fix):
                    values["nss"] = nss(p_all[t], fix)
                    values["auc_judd"] = auc_judd(p_all[t], fix, jitter=True, rng=rng)
        except ValueError as err:
            raise ValueError(f"saliency_scores: frame {t}: {err}") from err
        for m, v in values.items():
            if np.isnan(v):
                n_nan[m] += 1
            else:
                per_frame[m].append((t, v))

    out: dict[str, Any] = {"n_frames": int(n_frames), "skipped_empty_gt": int(skipped)}
    if ids is not None:
        out["n_videos"] = len(dict.fromkeys(ids))
    for m in _METRICS:
        vals = [v for _, v in per_frame[m]]
        out[m] = _mean_or_none(vals)
        out[f"n_frames_{m}"] = len(vals)
        out[f"n_nan_{m}"] = int(n_nan[m])
        if ids is not None:
            by_video: dict[Any, list[float]] = {}
            for t, v in per_frame[m]:
                by_video.setdefault(ids[t], []).append(v)
            video_means = [float(np.mean(v)) for v in by_video.values()]
            out[f"{m}_video_mean"] = _mean_or_none(video_means)
            out[f"n_videos_{m}"] = len(video_means)
    return out
