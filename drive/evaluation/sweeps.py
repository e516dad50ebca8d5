"""Summaries of a Hydra sweep of ``drive-train``: runs grouped by configuration, with intervals over seeds and
over test videos.

A run is a folder with a ``results.json``; its configuration is its command-line overrides (from
``.hydra/overrides.yaml``) without ``seed`` and ``hydra.*``, so runs that differ only in the seed form one
group.

Two kinds of interval:

* :func:`interval`, :func:`summarize`, :func:`aggregate`: Student's t over the seeds' numbers in
  ``results.json``, mean ± t(0.975, n-1) · std / sqrt(n). Quick, but blind to the test set's own sampling error,
  and it can leave the metric's range (an AUC interval reaching past 1).
* :func:`hierarchical_bootstrap` and :func:`paired_bootstrap`: percentile bootstrap over seeds × test videos,
  the metrics recomputed from each run's test score dump (``test_scores.npz``) by :class:`RunTables`. Every
  resampled value is a mean of values of the metric, so the interval stays inside the metric's range.

The bootstrap. Resample b of a configuration with n runs (seeds) on a test set of P positive and Q negative videos:

1. n seeds are drawn with replacement from the n runs;
2. the test videos are drawn with replacement, stratified by label (P from the positives, Q from the negatives,
   so both classes are present at their own sizes). With ``videos="shared"`` (the default) one draw per resample
   serves every drawn seed (and both sides of a paired comparison): the runs were all scored on the same test
   videos, so the test set's sampling error is common to the seeds and does not shrink with their number. With
   ``videos="per_seed"`` each drawn seed gets a draw of its own (the nested two-stage bootstrap); that treats the
   seeds' test sets as independent samples, which they are not here, and so narrows the test-set part of the
   interval by up to sqrt(n);
3. each drawn run's metric is computed on its drawn videos (exactly the protocol's value on the resampled dump:
   a resample is a vector of integer counts per video, and the metric of a dump with repeated videos is a
   weighted one), and the resample's value is the mean over the n drawn seeds.

The interval is the 2.5 and 97.5 percentiles (NumPy's linear interpolation) of the B values; the point estimate
is the mean over seeds of each run's metric on its full test set. Everything is seeded
(``numpy.random.default_rng``): the same ``seed`` gives the same numbers.
"""

from __future__ import annotations

import json
import math
import re
import warnings
from collections import defaultdict
from collections.abc import Mapping, Sequence
from itertools import combinations
from pathlib import Path

import numpy as np
from scipy import stats

from .protocols.common import _R80, _first_alarm, _prepare, _reference_curve, fpr_suffix
from .protocols.corrected import scored_frames
from .protocols.drive2021 import _DRIVE_THRESHOLDS, _drive_pr_from_counts

VIDEOS = ("shared", "per_seed")
_CHUNK = 2_000_000  # resampled operating points (resamples x thresholds) held in memory at once


def configuration(run: Path) -> str:
    """The run's overrides without the seed, e.g. ``agent=sl``; '(defaults)' when only the seed was set."""
    overrides = run / ".hydra" / "overrides.yaml"
    if overrides.is_file():
        items = [line.strip().lstrip("- ").strip() for line in overrides.read_text().splitlines() if line.strip()]
        items = [i.strip("'\"") for i in items if not i.strip("'\"").startswith(("seed=", "hydra."))]
        return ",".join(sorted(items)) or "(defaults)"
    return run.parent.name


def run_seed(run: Path) -> int | None:
    """The run's seed: its ``seed=`` override, else the top-level ``seed:`` of ``.hydra/config.yaml``; None when
    neither says."""
    overrides = run / ".hydra" / "overrides.yaml"
    if overrides.is_file():
        for line in overrides.read_text().splitlines():
            found = re.fullmatch(r"seed=(-?\d+)", line.strip().lstrip("- ").strip().strip("'\""))
            if found:
                return int(found.group(1))
    config = run / ".hydra" / "config.yaml"
    if config.is_file():
        found = re.search(r"^seed:\s*(-?\d+)\s*$", config.read_text(), flags=re.MULTILINE)
        if found:
            return int(found.group(1))
    return None


def runs_by_configuration(sweep: str | Path) -> dict[str, list[Path]]:
    """Run folders below ``sweep`` (those holding ``results.json``), grouped by :func:`configuration`."""
    groups: dict[str, list[Path]] = defaultdict(list)
    for path in sorted(Path(sweep).rglob("results.json")):
        groups[configuration(path.parent)].append(path.parent)
    return dict(groups)


def interval(values) -> dict[str, float]:
    """n, mean, std (ddof 1) and the 95% t-interval of the values; NaN bounds for a single value."""
    values = np.asarray(values, dtype=float)
    n = len(values)
    if n == 0:
        raise ValueError("an interval needs at least one value")
    mean = float(values.mean())
    std = float(values.std(ddof=1)) if n > 1 else 0.0
    half = float(stats.t.ppf(0.975, n - 1) * std / math.sqrt(n)) if n > 1 else float("nan")
    return {"n": n, "mean": mean, "std": std, "half_width": half, "ci_low": mean - half, "ci_high": mean + half}


def summarize(records: list[dict]) -> dict[str, dict[str, float]]:
    """:func:`interval` of every numeric metric across ``records`` (one metrics dict per seed)."""
    numeric = [{k for k, v in r.items() if isinstance(v, (int, float)) and not isinstance(v, bool)} for r in records]
    return {metric: interval([r[metric] for r in records if metric in r]) for metric in sorted(set().union(*numeric))}


class RunFileError(ValueError):
    """A run's results file is missing, unreadable or damaged; the message names it."""


def read_results(run: str | Path) -> dict:
    """A run's ``results.json``; raises :class:`RunFileError` naming the file and what is wrong with it."""
    path = Path(run) / "results.json"
    try:
        results = json.loads(path.read_text())
    except OSError as err:
        raise RunFileError(f"{path}: cannot be read ({err.strerror or err})") from None
    except ValueError as err:
        raise RunFileError(f"{path}: not valid JSON ({err}); the file is damaged or was cut short") from None
    if not isinstance(results, dict):
        raise RunFileError(f"{path}: not a run's results (a JSON {type(results).__name__}, not an object)")
    return results


def aggregate(sweep: str | Path, split: str = "test") -> dict[str, dict[str, dict[str, float]]]:
    """{configuration: {metric: interval}} of the ``split`` metrics in each run's ``results.json``."""
    return {name: summarize([read_results(run)[split] for run in runs])
            for name, runs in runs_by_configuration(sweep).items()}


# --------------------------------------------------------------------------------------------------------------
# Metrics of reweighted dumps
# --------------------------------------------------------------------------------------------------------------


def rank_auc(scores, labels, counts=None) -> np.ndarray | float:
    """Video ROC AUC from rank statistics: the share of (positive, negative) pairs with the positive scored
    higher, a tie counting 1/2 (what ``sklearn.metrics.roc_auc_score`` computes as the area under the ROC curve).

    Args:
        scores: (N,) one score per video.
        labels: (N,) 0/1.
        counts: optional (R, N) non-negative weights per video, e.g. integer bootstrap counts (the AUC of the dump
            with video i repeated counts[r, i] times); None: every video once.

    Returns:
        A float without ``counts``, else an (R,) array (NaN for a row without both classes).
    """
    scores, labels = np.asarray(scores, dtype=float), np.asarray(labels)
    ranks = _Ranks(scores, labels == 1)
    if counts is None:
        return float(ranks.auc(np.ones((1, scores.size)))[0])
    return ranks.auc(np.asarray(counts, dtype=float))


class _Ranks:
    """Videos sorted by score with their tie groups, for weighted AUC and AP at many weightings at once."""

    def __init__(self, scores: np.ndarray, positive: np.ndarray) -> None:
        self.order = np.argsort(scores, kind="stable")
        ordered = scores[self.order]
        first = np.r_[True, ordered[1:] != ordered[:-1]]
        self.starts = np.flatnonzero(first)  # each tie group's first sorted position
        self.ends = np.r_[self.starts[1:], ordered.size]  # one past its last
        group = np.cumsum(first) - 1
        self.lo, self.hi = self.starts[group], self.ends[group]  # per sorted video: its group's bounds
        self.positive = positive[self.order].astype(float)

    def _split(self, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Sorted positive and negative weights and their cumulative sums with a leading 0 column."""
        ordered = counts[:, self.order]
        pos, neg = ordered * self.positive, ordered * (1.0 - self.positive)
        zeros = np.zeros((counts.shape[0], 1))
        return pos, neg, np.hstack([zeros, np.cumsum(pos, axis=1)]), np.hstack([zeros, np.cumsum(neg, axis=1)])

    def auc(self, counts: np.ndarray) -> np.ndarray:
        pos, neg, _, neg_cum = self._split(counts)
        below_and_half_ties = (neg_cum[:, self.lo] + neg_cum[:, self.hi]) / 2.0  # negatives below + ties / 2
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.sum(pos * below_and_half_ties, axis=1) / (pos.sum(axis=1) * neg.sum(axis=1))

    def ap(self, counts: np.ndarray) -> np.ndarray:
        """sklearn's ``average_precision_score``: the sum over the distinct scores, from the top, of the recall
        gained there times the precision there."""
        pos, neg, pos_cum, neg_cum = self._split(counts)
        n_pos, n_neg = pos_cum[:, -1:], neg_cum[:, -1:]
        tp = n_pos - pos_cum[:, self.starts]  # positives scoring >= the group's score
        fp = n_neg - neg_cum[:, self.starts]
        gained = pos_cum[:, self.ends] - pos_cum[:, self.starts]
        predicted = tp + fp
        precision = np.divide(tp, predicted, out=np.zeros_like(tp), where=predicted > 0)  # 0: nothing gained there
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.sum(gained * precision, axis=1) / n_pos[:, 0]


class RunTables:
    """One run's test score dump reduced to per-video tables, from which its metrics under one protocol are
    computed for many reweightings of its videos at once (a bootstrap resample is a vector of integer counts per
    video; the metric of the dump with video i repeated counts[i] times).

    ``corrected``: ``auc_video``, ``ap``, ``mtta``, ``tta_r80``, ``tta_fpr10`` and ``recall_fpr10`` (the suffix
    follows ``fpr``). ``drive2021``: ``auc_video``, ``ap``, ``mtta``. Each equals the protocol's value on the
    materialised resample (up to float rounding in sums); the threshold sweeps run over the thresholds where an
    operating point can change (a positive's running maximum before the accident, a negative's maximum), which
    give the same operating points as every distinct score.

    Args:
        dump: a score dump as :func:`drive.evaluation.report.load_dump` returns it (``scores`` per clip,
            ``labels``, ``toas`` in steps, ``fps``, optionally ``video_ids``).
        protocol: ``"corrected"`` or ``"drive2021"``.
        seed: the training seed of the run (pairs runs in :func:`paired_bootstrap`), None when unknown.
        fpr: the false-alarm rate of ``tta_fpr*`` (``corrected``).
        negatives: ``corrected``'s negative windows, "matched" (the default) or "whole" (fixed on the whole test
            set: a resample reweights the videos with their windows).
    """

    def __init__(self, dump: Mapping, protocol: str = "corrected", seed: int | None = None, fpr: float = 0.1,
                 negatives: str = "matched") -> None:
        if protocol not in ("corrected", "drive2021"):
            raise ValueError(f"resampled metrics exist for 'corrected' and 'drive2021', not {protocol!r}")
        clips = _prepare(dump["scores"], dump["labels"], dump["toas"], dump["fps"])
        self.protocol, self.seed, self.fpr, self.negatives = protocol, seed, float(fpr), negatives
        self.labels = clips.labels
        ids = dump.get("video_ids")
        self.video_ids = tuple(str(v) for v in (range(clips.n) if ids is None else ids))
        self._pos, self._neg = np.flatnonzero(clips.positive), np.flatnonzero(~clips.positive)
        self._memo: dict[tuple, dict[str, np.ndarray]] = {}
        if protocol == "corrected":
            self._build_corrected(clips)
        else:
            self._build_drive2021(clips)

    @classmethod
    def from_run(cls, run: str | Path, protocol: str = "corrected", fpr: float = 0.1) -> RunTables:
        """The tables of a run folder's ``test_scores.npz``, with the seed from its overrides."""
        from .report import load_dump

        run = Path(run)
        return cls(load_dump(run / "test_scores.npz", (protocol,)), protocol, run_seed(run), fpr)

    @property
    def names(self) -> tuple[str, ...]:
        """The metric keys :meth:`metrics` returns."""
        if self.protocol == "drive2021":
            return ("auc_video", "ap", "mtta")
        suffix = fpr_suffix(self.fpr)
        return ("auc_video", "ap", "mtta", "tta_r80", f"tta_fpr{suffix}", f"recall_fpr{suffix}")

    def full(self) -> dict[str, float]:
        """The metrics on the full test set (every video once): the protocol's own values."""
        return {k: float(v[0]) for k, v in self.metrics(np.ones((1, self.labels.size), dtype=np.int64)).items()}

    def metrics(self, counts: np.ndarray) -> dict[str, np.ndarray]:
        """{metric: (R,)} for the (R, N) counts per video; every row must hold both classes."""
        counts = np.asarray(counts, dtype=float)
        if counts.ndim != 2 or counts.shape[1] != self.labels.size:
            raise ValueError(f"counts must have shape (R, {self.labels.size}), got {counts.shape}")
        if np.any(counts[:, self._pos].sum(axis=1) == 0) or np.any(counts[:, self._neg].sum(axis=1) == 0):
            raise ValueError("every resample needs both a positive and a negative video")
        out = {"auc_video": self._ranks.auc(counts)}
        if self.protocol == "corrected":
            out["ap"] = self._ranks.ap(counts)
            step = max(1, _CHUNK // max(1, self._breaks.size))
            parts = [self._corrected_sweep(counts[i : i + step]) for i in range(0, counts.shape[0], step)]
            out.update({k: np.concatenate([p[k] for p in parts]) for k in parts[0]})
        else:
            out.update(self._drive2021_frames(counts))
        return out

    # ----------------------------------------------------------------------------------------------------------
    # corrected
    # ----------------------------------------------------------------------------------------------------------

    def _build_corrected(self, clips) -> None:
        scored = scored_frames(clips, self.negatives)
        video = np.array([float(e.max()) if e.size else 0.0 for e in scored])
        self._ranks = _Ranks(video, clips.positive)
        running = [np.maximum.accumulate(scored[i]) for i in self._pos if scored[i].size]
        neg_video = video[self._neg]
        breaks = np.unique(np.concatenate([*running, neg_video]))
        self._breaks = breaks[breaks > 0]  # a score of 0 never alarms
        k = self._breaks.size
        self._detected = np.zeros((self._pos.size, k))
        self._lead = np.zeros((self._pos.size, k))
        for row, i in enumerate(self._pos):
            first = _first_alarm(scored[i], self._breaks)
            self._detected[row] = first >= 0
            self._lead[row] = np.where(first >= 0, (clips.toas[i] - first) / clips.fps[i], 0.0)
        self._neg_alarm = (neg_video[:, None] >= self._breaks[None, :]).astype(float)

    def _corrected_sweep(self, counts: np.ndarray) -> dict[str, np.ndarray]:
        rows = counts.shape[0]
        suffix = fpr_suffix(self.fpr)
        names = ("mtta", "tta_r80", f"tta_fpr{suffix}", f"recall_fpr{suffix}")
        if self._breaks.size == 0:  # no score above 0: nothing ever alarms
            return {name: np.zeros(rows) for name in names}
        pos, neg = counts[:, self._pos], counts[:, self._neg]
        n_pos, n_neg = pos.sum(axis=1, keepdims=True), neg.sum(axis=1, keepdims=True)
        n_det = pos @ self._detected  # (R, K) detected positives per threshold, ascending thresholds
        recall = n_det / n_pos
        tta = (pos @ self._lead) / n_pos  # mean over all positives, misses counting 0
        mtta, tta_r80 = _recall_level_summaries(n_det, recall, tta)
        admissible = (neg @ self._neg_alarm) / n_neg <= self.fpr  # FPR falls as th rises: a suffix of columns
        lowest = np.argmax(admissible, axis=1)
        found = admissible[np.arange(rows), lowest]  # False: only +inf is admissible, nothing alarms
        take = np.arange(rows), lowest
        return dict(zip(names, (mtta, tta_r80, np.where(found, tta[take], 0.0), np.where(found, recall[take], 0.0)),
                        strict=True))

    # ----------------------------------------------------------------------------------------------------------
    # drive2021
    # ----------------------------------------------------------------------------------------------------------

    def _build_drive2021(self, clips) -> None:
        for i in self._pos:
            if clips.toas[i] >= clips.scores[i].size:
                raise ValueError(f"drive2021: positive clip {i} has no frame at or after its toa")
        post = {i: clips.scores[i][clips.toas[i] :] for i in self._pos}
        video = np.array([float(post[i].max()) if y == 1 else float(s[-1])  # B8: a negative's last frame
                          for i, (s, y) in enumerate(zip(clips.scores, clips.labels, strict=True))])
        self._ranks = _Ranks(video, clips.positive)
        th = _DRIVE_THRESHOLDS
        self._post_at = np.array([(post[i][:, None] >= th).sum(axis=0) for i in self._pos], dtype=float)
        self._post_n = np.array([post[i].size for i in self._pos], dtype=float)
        self._neg_at = np.array([(clips.scores[i][:, None] >= th).sum(axis=0) for i in self._neg], dtype=float)
        counted, lead = np.zeros(self._pos.size), np.zeros(self._pos.size)
        for row, i in enumerate(self._pos):  # B23: the first alarm >= 0.5 anywhere, a late one counting 0
            alarms = np.flatnonzero(clips.scores[i] >= 0.5)
            if alarms.size:
                counted[row] = 1.0
                lead[row] = max(clips.toas[i] / clips.fps[i] - alarms[0] / clips.fps[i], 0.0)
        self._counted, self._counted_lead = counted, counted * lead

    def _drive2021_frames(self, counts: np.ndarray) -> dict[str, np.ndarray]:
        pos, neg = counts[:, self._pos], counts[:, self._neg]
        tp, fp = pos @ self._post_at, neg @ self._neg_at
        precision, recall = _drive_pr_from_counts(tp, fp, (pos @ self._post_n)[:, None] - tp)
        ap = np.array([_reference_curve(p, r, None, drop_smallest_recall=True).ap
                       for p, r in zip(precision, recall, strict=True)])
        counted = pos @ self._counted
        lead = np.divide(pos @ self._counted_lead, counted, out=np.zeros_like(counted), where=counted > 0)
        return {"ap": ap, "mtta": lead}


def _recall_level_summaries(n_det: np.ndarray, recall: np.ndarray, tta: np.ndarray) -> tuple[np.ndarray, ...]:
    """``mtta`` and ``tta_r80`` of ``corrected`` for each row of a threshold sweep (columns: ascending
    thresholds, so detections never increase along a row and a recall level is a run of equal columns)."""
    rows, k = n_det.shape
    new = np.ones((rows, k), dtype=bool)
    new[:, 1:] = n_det[:, 1:] != n_det[:, :-1]
    start = np.flatnonzero(new.ravel())  # each (row, recall level) run, in row-major order
    best = np.maximum.reduceat(tta.ravel(), start)  # the largest TTA at each recall level
    row = start // k
    level, at = n_det.ravel()[start], recall.ravel()[start]
    real = level > 0  # recall 0 is not a level
    n_levels = np.bincount(row[real], minlength=rows)
    mtta = np.bincount(row[real], weights=best[real], minlength=rows) / np.maximum(n_levels, 1)
    # tta_r80: interpolate between the smallest level >= 0.8 (the last such run of the row: recall falls along
    # it) and the next lower level, or (0, 0) when there is none.
    reach = np.bincount(row, weights=at >= _R80, minlength=rows).astype(np.int64)
    first_run = np.searchsorted(row, np.arange(rows))
    hi = first_run + np.maximum(reach, 1) - 1
    lo = np.minimum(hi + 1, start.size - 1)
    lower = (hi + 1 < start.size) & (row[lo] == np.arange(rows)) & (level[lo] > 0)
    x0, y0 = np.where(lower, at[lo], 0.0), np.where(lower, best[lo], 0.0)
    x1, y1 = at[hi], best[hi]
    with np.errstate(invalid="ignore", divide="ignore"):
        between = (y1 - y0) / (x1 - x0) * (_R80 - x0) + y0  # np.interp's formula
    tta_r80 = np.where(reach > 0, np.where(x1 == _R80, y1, between), 0.0)
    return mtta, tta_r80


# --------------------------------------------------------------------------------------------------------------
# Bootstrap over seeds x test videos
# --------------------------------------------------------------------------------------------------------------


def _check(resamples: int, seed: int, videos: str, level: float) -> None:
    if isinstance(resamples, bool) or not isinstance(resamples, (int, np.integer)) or resamples < 1:
        raise ValueError(f"resamples must be a positive integer, got {resamples!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    if videos not in VIDEOS:
        raise ValueError(f"videos must be one of {VIDEOS}, got {videos!r}")
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level!r}")


def _same_test_set(runs: Sequence[RunTables]) -> None:
    first = runs[0]
    for run in runs[1:]:
        if run.video_ids != first.video_ids or not np.array_equal(run.labels, first.labels):
            raise ValueError("the runs were not scored on the same test videos (video_ids and labels, in order)")
        if run.names != first.names:
            raise ValueError(f"the runs report different metrics: {first.names} and {run.names}")


def _draw_videos(rng: np.random.Generator, labels: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """(*shape, N) counts: each class's videos drawn with replacement, as many as the class has."""
    counts = np.zeros((*shape, labels.size), dtype=np.int64)
    for members in (np.flatnonzero(labels == 1), np.flatnonzero(labels != 1)):
        counts[..., members] = rng.multinomial(members.size, np.full(members.size, 1.0 / members.size), size=shape)
    return counts


def _video_rng(seed: int) -> np.random.Generator:
    return np.random.default_rng([seed, 0])  # the video draws: the same for every configuration of one seed


def _seed_rng(seed: int) -> np.random.Generator:
    return np.random.default_rng([seed, 1])


def _slot_means(runs: Sequence[RunTables], picks: np.ndarray, seed: int, videos: str,
                slot_counts: np.ndarray | None) -> dict[str, np.ndarray]:
    """{metric: (B,)} the mean over the drawn seeds; ``picks`` (B, n) indexes ``runs``."""
    b, n = picks.shape
    names = runs[0].names
    if videos == "shared":
        values = {}
        for r, run in enumerate(runs):
            key = ("shared", seed, b, run.labels.tobytes())
            if key not in run._memo:  # the draw depends only on (seed, B, labels): computed once per run
                run._memo = {key: run.metrics(_draw_videos(_video_rng(seed), run.labels, (b,)))}
            for name in names:
                values.setdefault(name, np.empty((len(runs), b)))[r] = run._memo[key][name]
        return {name: v[picks, np.arange(b)[:, None]].mean(axis=1) for name, v in values.items()}
    assert slot_counts is not None
    out = {name: np.empty((b, n)) for name in names}
    for r, run in enumerate(runs):
        chosen = picks == r
        if np.any(chosen):
            got = run.metrics(slot_counts[:, :n][chosen])
            for name in names:
                out[name][chosen] = got[name]
    return {name: v.mean(axis=1) for name, v in out.items()}


def _percentiles(values: np.ndarray, level: float) -> tuple[float, float]:
    tail = 100.0 * (1.0 - level) / 2.0
    lo, hi = np.percentile(values, [tail, 100.0 - tail])
    return float(lo), float(hi)


def hierarchical_bootstrap(runs: Sequence[RunTables], resamples: int = 1000, seed: int = 0, videos: str = "shared",
                           level: float = 0.95) -> dict[str, dict[str, float]]:
    """Percentile interval of one configuration's metrics over seeds x test videos (see the module docstring).

    Args:
        runs: one :class:`RunTables` per seed, all of one protocol and scored on one test set.
        resamples: B.
        seed: seed of the draws; the same seed gives the same intervals.
        videos: ``"shared"`` (one video draw per resample for every seed) or ``"per_seed"``.
        level: coverage of the interval.

    Returns:
        {metric: {"point", "ci_low", "ci_high", "half_width" (half the interval's length), "n_seeds",
        "resamples"}}; ``point`` is the mean over the runs of the full-test-set metric.
    """
    _check(resamples, seed, videos, level)
    runs = list(runs)
    if not runs:
        raise ValueError("a bootstrap needs at least one run")
    _same_test_set(runs)
    n = len(runs)
    picks = _seed_rng(seed).integers(0, n, size=(resamples, n))
    slot_counts = None
    if videos == "per_seed":
        slot_counts = _draw_videos(_video_rng(seed), runs[0].labels, (resamples, n))
    sampled = _slot_means(runs, picks, seed, videos, slot_counts)
    full = [run.full() for run in runs]
    out = {}
    for name, values in sampled.items():
        lo, hi = _percentiles(values, level)
        out[name] = {"point": float(np.mean([f[name] for f in full])), "ci_low": lo, "ci_high": hi,
                     "half_width": (hi - lo) / 2.0, "n_seeds": n, "resamples": int(resamples)}
    return out


def _pairing(runs_a: list[RunTables], runs_b: list[RunTables]) -> list[RunTables] | None:
    """B's runs in the order of A's seeds when both configurations ran the same seeds, else None."""
    seeds_a, seeds_b = [r.seed for r in runs_a], [r.seed for r in runs_b]
    if None in seeds_a or None in seeds_b or len(set(seeds_a)) != len(seeds_a) or set(seeds_a) != set(seeds_b):
        return None
    by_seed = {r.seed: r for r in runs_b}
    return [by_seed[s] for s in seeds_a]


def paired_bootstrap(runs_a: Sequence[RunTables], runs_b: Sequence[RunTables], resamples: int = 1000, seed: int = 0,
                     videos: str = "shared", level: float = 0.95) -> dict[str, dict[str, float]]:
    """The bootstrap distribution of "A minus B" for two configurations scored on the same test videos.

    Every resample draws the test videos once for both (``videos="shared"``; with ``"per_seed"``, one draw per
    seed slot, the same for A's and B's run in that slot). Seeds are paired when both configurations ran the
    same set of seeds (each draw takes seed s of A together with seed s of B), and drawn independently
    otherwise. The difference of the two seed means is recorded.

    Returns:
        {metric: {"diff" (point A minus point B), "ci_low", "ci_high", "half_width", "p_a_better" (share of
        resamples with A > B), "p_b_better", "paired" (whether the seeds were paired), "resamples"}}.

    Raises:
        ValueError: the runs were not scored on the same test videos in the same order, or report other metrics.
    """
    _check(resamples, seed, videos, level)
    runs_a, runs_b = list(runs_a), list(runs_b)
    if not runs_a or not runs_b:
        raise ValueError("a paired bootstrap needs runs on both sides")
    _same_test_set(runs_a + runs_b)
    matched = _pairing(runs_a, runs_b)
    rng = _seed_rng(seed)
    if matched is not None:
        runs_b = matched
        picks_a = picks_b = rng.integers(0, len(runs_a), size=(resamples, len(runs_a)))
    else:
        picks_a = rng.integers(0, len(runs_a), size=(resamples, len(runs_a)))
        picks_b = rng.integers(0, len(runs_b), size=(resamples, len(runs_b)))
    slot_counts = None
    if videos == "per_seed":
        slots = max(len(runs_a), len(runs_b))
        slot_counts = _draw_videos(_video_rng(seed), runs_a[0].labels, (resamples, slots))
    a = _slot_means(runs_a, picks_a, seed, videos, slot_counts)
    b = _slot_means(runs_b, picks_b, seed, videos, slot_counts)
    full_a, full_b = [r.full() for r in runs_a], [r.full() for r in runs_b]
    out = {}
    for name in a:
        diff = a[name] - b[name]
        lo, hi = _percentiles(diff, level)
        point = float(np.mean([f[name] for f in full_a]) - np.mean([f[name] for f in full_b]))
        out[name] = {"diff": point, "ci_low": lo, "ci_high": hi, "half_width": (hi - lo) / 2.0,
                     "p_a_better": float(np.mean(diff > 0)), "p_b_better": float(np.mean(diff < 0)),
                     "paired": matched is not None, "resamples": int(resamples)}
    return out


def gap_share(runs: Sequence[RunTables], floor: Sequence[RunTables], ceiling: Sequence[RunTables],
              resamples: int = 1000, seed: int = 0, videos: str = "shared", level: float = 0.95,
              share: float = 0.5) -> dict[str, dict[str, float]]:
    """Where a configuration sits between a floor and a ceiling, ``(x - f) / (c - f)``, with a paired interval.

    All three were scored on the same test videos and ran the same seeds: each resample draws the seeds once and
    the videos once for all three (as :func:`paired_bootstrap` pairs two), so the share's interval holds the
    error of the gap itself. A resample whose gap ``c - f`` is 0 or below carries no share and is left out
    (``resamples_kept`` says how many remain); a gap that is not clear of 0 gives an interval too wide to mean
    anything, which the interval shows.

    ``share`` names a target: ``margin`` is ``x - f - share * (c - f)`` (above 0: the row recovers more than that
    share of the gap), with its own interval and the probability it is above 0, which stays defined where a
    ratio's would not.

    Returns:
        {metric: {"point", "ci_low", "ci_high", "margin", "margin_low", "margin_high", "p_margin", "share",
        "resamples_kept"}}; ``point`` from the three rows' full-test-set means (None where that gap is 0).

    Raises:
        ValueError: the three were not scored on the same test videos, or did not run the same seeds.
    """
    _check(resamples, seed, videos, level)
    runs, floor, ceiling = list(runs), list(floor), list(ceiling)
    if not runs or not floor or not ceiling:
        raise ValueError("a gap share needs runs in the row, the floor and the ceiling")
    _same_test_set(runs + floor + ceiling)
    matched_floor, matched_ceiling = _pairing(runs, floor), _pairing(runs, ceiling)
    if matched_floor is None or matched_ceiling is None:
        raise ValueError("a gap share pairs seeds: the row, the floor and the ceiling must have run the same seeds")
    picks = _seed_rng(seed).integers(0, len(runs), size=(resamples, len(runs)))
    slot_counts = None
    if videos == "per_seed":
        slot_counts = _draw_videos(_video_rng(seed), runs[0].labels, (resamples, len(runs)))
    x = _slot_means(runs, picks, seed, videos, slot_counts)
    f = _slot_means(matched_floor, picks, seed, videos, slot_counts)
    c = _slot_means(matched_ceiling, picks, seed, videos, slot_counts)
    fulls = [[r.full() for r in group] for group in (runs, floor, ceiling)]  # once per run, not per metric
    out = {}
    for name in x:
        points = [float(np.mean([f[name] for f in group])) for group in fulls]
        gap_point = points[2] - points[1]
        gap = c[name] - f[name]
        kept = gap > 0
        ratio = (x[name][kept] - f[name][kept]) / gap[kept]
        lo, hi = _percentiles(ratio, level) if kept.any() else (float("nan"), float("nan"))
        margin = x[name] - f[name] - share * gap
        m_lo, m_hi = _percentiles(margin, level)
        out[name] = {"point": (points[0] - points[1]) / gap_point if gap_point else None,
                     "ci_low": lo, "ci_high": hi,
                     "margin": points[0] - points[1] - share * gap_point, "margin_low": m_lo, "margin_high": m_hi,
                     "p_margin": float(np.mean(margin > 0)), "share": share, "resamples_kept": int(kept.sum())}
    return out


def resolution(configs: Mapping[str, Sequence[RunTables]], resamples: int = 1000, seed: int = 0,
               videos: str = "shared", level: float = 0.95) -> dict[str, dict[str, float]]:
    """The smallest difference the benchmark resolves, per metric: the half-widths of the paired difference
    intervals (:func:`paired_bootstrap`) between every two configurations, summarised by their median (the
    resolution), minimum and maximum. A difference larger than a pair's half-width puts that pair's interval
    clear of 0; the median is the typical such size between the rows of this benchmark.

    Returns:
        {metric: {"median", "min", "max", "pairs"}}; empty with fewer than two configurations.
    """
    names = list(configs)
    widths: dict[str, list[float]] = defaultdict(list)
    for a, b in combinations(names, 2):
        for metric, result in paired_bootstrap(configs[a], configs[b], resamples, seed, videos, level).items():
            widths[metric].append(result["half_width"])
    return {metric: {"median": float(np.median(w)), "min": float(np.min(w)), "max": float(np.max(w)),
                     "pairs": len(w)} for metric, w in widths.items()}


def seed_band(values, resamples: int = 1000, seed: int = 0, level: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """Percentile bootstrap band of a mean over seeds, column by column.

    Args:
        values: (n_seeds, E) one row per seed (e.g. a validation metric per epoch); NaN entries are left out.

    Returns:
        (low, high), each (E,): the percentiles of the mean of n seeds drawn with replacement. A mean of values
        inside the metric's range stays inside it, so an AUC band stays in [0, 1]; one seed gives a band of width 0.
    """
    values = np.atleast_2d(np.asarray(values, dtype=float))
    _check(resamples, seed, "shared", level)
    n = values.shape[0]
    picks = _seed_rng(seed).integers(0, n, size=(resamples, n))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN column (no seed has the metric) stays NaN
        means = np.nanmean(values[picks], axis=1)  # (B, E)
        tail = 100.0 * (1.0 - level) / 2.0
        low, high = np.nanpercentile(means, [tail, 100.0 - tail], axis=0)
    return low, high
