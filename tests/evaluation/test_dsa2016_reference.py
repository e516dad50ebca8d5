"""The ``dsa2016`` protocol against a literal NumPy transcription of DSA-RNN's ``accident.py::evaluation``.

The transcription below follows the reference statement by statement (Python 3 syntax, names of its own): one row
per value of ``sorted(all_pred.flatten())``, duplicates included; the ``Th == 0`` skip, which always applies because
``length`` has just been set to a list; NaN precision / recall / time where a count is 0; ``np.argsort`` with the
default kind; every unique recall kept, the maximum per group and the last group's first row; the NaN-precision
filter; AP, mTTA and TTA@R80 as printed (x 5 s). It is called with ``total_time`` = T (the reference's arrays are
N x 90 and the dumps here N x T), the protocol with ``n_frames`` = T.

The reference prints NaN for mTTA when a group has a NaN time (a recall-0 group with a threshold at which no video is
a TP); the protocol leaves such groups out, so there the comparison is with the mean of the reference's other
groups (what the project defines). In this process NumPy sorts with whatever SIMD sort it finds, so the protocol is
asked for ``argsort="numpy"``; the classic order (the default) is checked in ``test_reference_tie_order``.
"""

import functools

import numpy as np
import pytest

from drive.evaluation.protocols import evaluate
from tests.tolerance import assert_close_to_scale

REL = 1e-12  # float rounding of sums taken in another order, relative to the values' scale


def transcribed_dsa_evaluation(all_pred, all_labels, total_time=90, length=None):
    """DSA-RNN's evaluation(all_pred, all_labels, total_time, vis=False, length): (AP, mTTA, TTA@R80, times, recalls)
    with the times and recalls of its unique-recall groups (after its NaN-precision filter)."""
    if length is not None:
        padded = np.zeros(all_pred.shape)
        for idx, vid in enumerate(length):
            padded[idx, total_time - vid :] = all_pred[idx, total_time - vid :]
        all_pred = np.array(padded)
        n_rows = sum(length)
    else:
        length = [total_time] * all_pred.shape[0]
        n_rows = all_pred.shape[0] * total_time
    prec_rows = np.zeros(n_rows)
    rec_rows = np.zeros(n_rows)
    time_rows = np.zeros(n_rows)
    row = 0
    ap = 0.0
    for th in sorted(all_pred.flatten()):
        if length is not None and th == 0:  # length is a list by now: every threshold 0 is skipped
            continue
        hits = 0.0
        alarmed = 0.0
        lag = 0.0
        n_hit = 0.0
        for i in range(len(all_pred)):
            hit_steps = np.where(all_pred[i] * all_labels[i] >= th)
            hits += float(len(hit_steps[0]) > 0)
            if float(len(hit_steps[0]) > 0) > 0:
                lag += hit_steps[0][0] / float(length[i])
                n_hit = n_hit + 1
            alarmed += float(len(np.where(all_pred[i] >= th)[0]) > 0)
        if alarmed == 0:
            prec_rows[row] = np.nan
        else:
            prec_rows[row] = hits / alarmed
        if np.sum(all_labels) == 0:
            rec_rows[row] = np.nan
        else:
            rec_rows[row] = hits / np.sum(all_labels)
        if n_hit == 0:
            time_rows[row] = np.nan
        else:
            time_rows[row] = 1 - lag / n_hit
        row += 1

    order = np.argsort(rec_rows)
    prec_rows = prec_rows[order]
    rec_rows = rec_rows[order]
    time_rows = time_rows[order]
    _, starts = np.unique(rec_rows, return_index=1)
    times = np.zeros(len(starts))
    precs = np.zeros(len(starts))
    for g in range(len(starts) - 1):
        times[g] = np.max(time_rows[starts[g] : starts[g + 1]])
        precs[g] = np.max(prec_rows[starts[g] : starts[g + 1]])
    times[-1] = time_rows[starts[-1]]
    precs[-1] = prec_rows[starts[-1]]
    recs = rec_rows[starts]
    times = times[~np.isnan(precs)]
    recs = recs[~np.isnan(precs)]
    precs = precs[~np.isnan(precs)]

    if recs[0] != 0:
        ap += precs[0] * (recs[0] - 0)
    for g in range(1, len(precs)):
        ap += (precs[g - 1] + precs[g]) * (recs[g] - recs[g - 1]) / 2
    mtta = np.mean(times) * 5
    times_by_recall = times[np.argsort(recs)]
    sorted_recalls = np.sort(recs)
    tta_r80 = times_by_recall[np.argmin(np.abs(sorted_recalls - 0.8))] * 5
    return ap, mtta, tta_r80, times, recs


def dsa_dump(seed, n=30, t=20, decimals=None, constant_every=0, negative_on_top=False, zero_clips=0):
    """Random scores (rising towards the end for positives, as DAD's accident at the last frame) and labels."""
    rng = np.random.default_rng(seed)
    labels = (rng.random(n) < 0.4).astype(np.int64)
    labels[:2] = (1, 0)
    scores = rng.random((n, t)) * 0.7
    for i in np.flatnonzero(labels):
        scores[i] = np.clip(scores[i] + 0.3 * np.linspace(0, 1, t) * rng.random(), 0, 1)
    if decimals is not None:
        scores = np.round(scores, decimals)  # many tied scores, and some exactly 0
    if constant_every:
        for i in range(0, n, constant_every):
            scores[i] = scores[i, 0]  # clips whose scores are all equal
    if negative_on_top:
        scores[1, t // 2] = 1.0  # a negative holds the top score: a recall-0 group with a NaN time
    for i in range(zero_clips):
        scores[2 + i] = 0.0  # clips scored 0 throughout: rows skipped by the reference, left 0
    return scores, labels


DSA_DUMPS = [
    {"seed": 0},
    {"seed": 1, "decimals": 2},
    {"seed": 2, "decimals": 1, "constant_every": 4},
    {"seed": 3, "decimals": 2, "negative_on_top": True},
    {"seed": 4, "decimals": 2, "zero_clips": 3},
    {"seed": 5, "decimals": 3, "constant_every": 3, "zero_clips": 2, "negative_on_top": True},
    {"seed": 6, "n": 50, "t": 24, "decimals": 2},
]


def dsa_expected(reference):
    """The reference's (AP, mTTA, TTA@R80), with the groups whose time is NaN left out as the protocol defines."""
    ap, mtta, tta_r80, times, recalls = reference
    defined = ~np.isnan(times)
    if np.isnan(mtta):
        mtta = np.mean(times[defined]) * 5
    if np.isnan(tta_r80):
        tta_r80 = times[defined][np.argmin(np.abs(recalls[defined] - 0.8))] * 5
    return ap, mtta, tta_r80


def assert_dsa_matches(result, reference, what):
    expected = dsa_expected(reference)
    actual = (result["ap"], result["mtta"], result["tta_r80"])
    assert_close_to_scale(actual, expected, REL, what)


@functools.cache
def dsa_case(index):
    """Dump ``index`` of DSA_DUMPS and the transcribed reference's result on it in this process."""
    scores, labels = dsa_dump(**DSA_DUMPS[index])
    return scores, labels, transcribed_dsa_evaluation(scores, labels.reshape(-1, 1), total_time=scores.shape[1])


@pytest.mark.parametrize("index", range(len(DSA_DUMPS)), ids=[f"seed{d['seed']}" for d in DSA_DUMPS])
def test_dsa2016_matches_transcribed_reference_with_this_numpy(index):
    scores, labels, reference = dsa_case(index)
    t = scores.shape[1]
    toas = np.where(labels == 1, t, -1)  # not used by dsa2016
    result = evaluate(scores, labels, toas, 20.0, protocol="dsa2016", n_frames=t, argsort="numpy")
    assert_dsa_matches(result, reference, f"dsa2016 {DSA_DUMPS[index]}")


def test_dump_cases_cover_the_reference_nan_and_zero_rows():
    # Some dumps make the reference print NaN for mTTA (a negative on top), some have zero rows (exact zeros).
    cases = [dsa_case(i) for i in range(len(DSA_DUMPS))]
    assert any(np.isnan(reference[1]) for _, _, reference in cases)
    assert any(not np.isnan(reference[1]) for _, _, reference in cases)
    assert any(np.any(scores == 0) for scores, _, _ in cases)
