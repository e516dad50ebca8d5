"""The ``ustring2020`` protocol against a literal NumPy transcription of UString's ``src/eval_tools.py::evaluation``.

The transcription below follows the reference statement by statement (its zero-initialised arrays sized by the
number of evaluated frames, its ``continue`` branches, ``np.argsort`` with the default kind, the dropped first unique
recall, the last group's first point), with names of its own. Negatives carry toa = T + 1, as UString's loaders set.
The dumps are sized like real data: fewer kept thresholds than evaluated frames, so the reference neither fails nor
drops a real point. In this process NumPy sorts with whatever SIMD sort it finds, so the protocol is asked for
``argsort="numpy"``; the classic order (the default) is checked in ``test_reference_tie_order``.
"""

import numpy as np
import pytest

from drive.evaluation.protocols import evaluate
from tests.tolerance import assert_close_to_scale

REL = 1e-12  # float rounding of sums taken in another order, relative to the values' scale


def transcribed_evaluation(pred, labels, toa, fps):
    """UString's evaluation(all_pred, all_labels, time_of_accidents, fps): (AP, mTTA, TTA@R80, P@R80)."""
    frames = []
    lowest = np.inf
    n_frames = 0
    for i in range(len(toa)):
        clip = pred[i, : int(toa[i])] if labels[i] > 0 else pred[i, :]
        lowest = min(lowest, np.min(clip))
        frames.append(clip)
        n_frames += len(clip)
    seconds = pred.shape[1] / fps

    prec_rows, rec_rows, time_rows = np.zeros(n_frames), np.zeros(n_frames), np.zeros(n_frames)
    row = 0
    for th in np.arange(max(lowest, 0), 1.0, 0.001):
        hits, alarmed, lag, n_hit = 0.0, 0.0, 0.0, 0.0
        for i, clip in enumerate(frames):
            hit_steps = np.where(clip * labels[i] >= th)[0]
            hits += float(hit_steps.size > 0)
            if hit_steps.size > 0:
                lag += hit_steps[0] / float(toa[i])
                n_hit += 1
            alarmed += float(np.where(clip >= th)[0].size > 0)
        if alarmed == 0:
            continue
        prec_rows[row] = hits / alarmed
        if np.sum(labels) == 0:
            continue
        rec_rows[row] = hits / np.sum(labels)
        if n_hit == 0:
            continue
        time_rows[row] = 1 - lag / n_hit
        row += 1
    assert row < n_frames, "dump too small: the reference would fail or drop a real point"

    order = np.argsort(rec_rows)
    prec_rows, rec_rows, time_rows = prec_rows[order], rec_rows[order], time_rows[order]
    starts = np.unique(rec_rows, return_index=True)[1][1:]
    times = np.zeros(len(starts))
    precs = np.zeros(len(starts))
    for g in range(len(starts) - 1):
        times[g] = np.max(time_rows[starts[g] : starts[g + 1]])
        precs[g] = np.max(prec_rows[starts[g] : starts[g + 1]])
    times[-1] = time_rows[starts[-1]]
    precs[-1] = prec_rows[starts[-1]]
    recs = rec_rows[starts]

    ap = 0.0
    if recs[0] != 0:
        ap += precs[0] * (recs[0] - 0)
    for g in range(1, len(precs)):
        ap += (precs[g - 1] + precs[g]) * (recs[g] - recs[g - 1]) / 2
    mtta = np.mean(times) * seconds
    times_by_recall = times[np.argsort(recs)]
    tta_r80 = times_by_recall[np.argmin(np.abs(np.sort(recs) - 0.8))] * seconds
    p_r80 = precs[np.where(recs >= 0.8)[0][0]]  # DSTA's evaluation_P_R80
    return ap, mtta, tta_r80, p_r80


def random_dump(seed, n=40, t=60, decimals=None, constant_every=0, zero_score=False):
    """Random scores (rising before the accident for positives), labels and toa step indices."""
    rng = np.random.default_rng(seed)
    labels = (rng.random(n) < 0.5).astype(np.int64)
    labels[:2] = (1, 0)
    toa = np.where(labels == 1, rng.integers(t // 3, t + 1, n), -1)
    scores = rng.random((n, t)) * 0.6
    for i in np.flatnonzero(labels):
        ramp = np.clip((np.arange(t) - toa[i] + 20) / 20, 0, 1)
        scores[i] = np.clip(scores[i] + 0.4 * ramp * rng.random(), 0, 1)
    if decimals is not None:
        scores = np.round(scores, decimals)  # many tied scores
    if constant_every:
        for i in range(0, n, constant_every):
            scores[i] = scores[i, 0]  # clips whose scores are all equal
    if zero_score:
        scores[1, 3] = 0.0  # minimum exactly 0: the first threshold is 0 and negatives count as TPs there
    return scores, labels, toa


DUMPS = [
    {"seed": 0},
    {"seed": 1, "decimals": 2},
    {"seed": 2, "decimals": 2, "constant_every": 4},
    {"seed": 3, "constant_every": 3},
    {"seed": 4, "zero_score": True},
    {"seed": 5, "decimals": 3, "constant_every": 5, "zero_score": True},
    {"seed": 6, "n": 60, "t": 50, "decimals": 2},
]


def reference_toas(scores, labels, toa):
    """The toas UString's loaders give its evaluation: a positive's accident step, T + 1 for a negative."""
    return np.where(labels == 1, toa, scores.shape[1] + 1)


def assert_ustring_matches(result, reference, what):
    actual = (result["ap"], result["mtta"], result["tta_r80"], result["p_at_r80"])
    assert_close_to_scale(actual, reference, REL, what)


@pytest.mark.parametrize("dump", DUMPS, ids=[f"seed{d['seed']}" for d in DUMPS])
def test_ustring2020_matches_transcribed_reference_with_this_numpy(dump):
    scores, labels, toa = random_dump(**dump)
    fps = 20.0
    reference = transcribed_evaluation(scores, labels, reference_toas(scores, labels, toa), fps)
    result = evaluate(scores, labels, toa, fps, protocol="ustring2020", argsort="numpy")
    assert_ustring_matches(result, reference, f"ustring2020 {dump}")
