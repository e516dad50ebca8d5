"""``corrected``'s matched negative windows and its clip-blind clock AUC, worked by hand; a clock earns 0.5 on
matched windows; the bootstrap of the sweeps keeps each video's window as evaluate's does."""

import numpy as np
import pytest

from drive.evaluation import evaluate
from drive.evaluation.protocols.common import _prepare
from drive.evaluation.protocols.corrected import matched_windows
from drive.evaluation.sweeps import RunTables


def test_the_windows_by_hand():
    # positives: toa 2 at 2 steps/s (1 s) and toa 3 at 1 step/s (3 s); two negatives of 10 steps at 2 steps/s:
    # the 1st gets index floor(0.5 / 2 x 2) = 0 -> 1 s -> 2 steps, the 2nd floor(1.5 / 2 x 2) = 1 -> 3 s -> 6 steps
    labels, toas = np.array([1, 0, 1, 0]), np.array([2, -1, 3, -1])
    fps, lengths = np.array([2.0, 2.0, 1.0, 2.0]), np.array([5, 10, 6, 10])
    assert matched_windows(labels, toas, fps, lengths).tolist() == [2, 2, 3, 6]
    assert matched_windows(labels, toas, fps, np.array([5, 1, 6, 4])).tolist() == [2, 1, 3, 4]  # 1 <= w <= length


def test_a_negative_is_scored_on_its_window_only():
    # the negatives alarm only after their windows (steps 2 and 6): whole clips rank them first, matched last
    scores = [np.array([0.6, 0.7, 0.1, 0.1, 0.1]), np.array([0.1, 0.1, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9]),
              np.array([0.8, 0.8, 0.8, 0.1, 0.1, 0.1]), np.array([0.2] * 6 + [0.95] * 4)]
    labels, toas, fps = [1, 0, 1, 0], [2, -1, 3, -1], [2.0, 2.0, 1.0, 2.0]
    whole = evaluate(scores, labels, toas, fps, protocol="corrected", negatives="whole")
    matched = evaluate(scores, labels, toas, fps, protocol="corrected", negatives="matched")
    assert whole["auc_video"] == 0.0 and matched["auc_video"] == 1.0
    # clock, the mean over the clips that have each step: 0.425, 0.45, 0.5, 0.325, 0.325, 0.4, then 0.925 (the two
    # long negatives). Matched: positives max(0.425, 0.45) = 0.45 and max(.., 0.5) = 0.5, negatives 0.45 (2 steps)
    # and 0.5 (6 steps): pairs won + ties / 2 = (0.5 + 0 + 1 + 0.5) / 4
    assert matched["auc_clock"] == pytest.approx(0.5)
    # whole: the negatives see the clock's 0.925 at their end: both positives below both negatives
    assert whole["auc_clock"] == 0.0
    with pytest.raises(ValueError, match="negatives must be one of whole, matched, got 'half'"):
        evaluate(scores, labels, toas, fps, protocol="corrected", negatives="half")


def test_a_clock_earns_half_on_matched_windows_wherever_the_accidents_fall():
    rng = np.random.default_rng(0)
    n, steps = 200, 30
    labels = np.arange(n) % 2
    toas = np.where(labels == 1, rng.integers(5, 28, n), -1)
    clock = np.linspace(0.05, 0.95, steps)
    scores = np.tile(clock, (n, 1))
    whole = evaluate(scores, labels, toas, 6.0, protocol="corrected", negatives="whole")
    matched = evaluate(scores, labels, toas, 6.0, protocol="corrected", negatives="matched")
    assert whole["auc_video"] < 0.2 and whole["auc_clock"] == whole["auc_video"]
    assert matched["auc_video"] == pytest.approx(0.5, abs=0.02) and matched["auc_clock"] == matched["auc_video"]


def test_the_sweeps_resample_videos_with_their_windows():
    rng = np.random.default_rng(1)
    n = 24
    labels = np.arange(n) % 2
    toas = np.where(labels == 1, rng.integers(3, 18, n), -1)
    scores = rng.uniform(0, 1, (n, 20))
    dump = {"scores": list(scores), "labels": labels, "toas": toas, "fps": np.full(n, 5.0)}
    tables = RunTables(dump, "corrected", negatives="matched")
    counts = np.zeros((1, n))
    picks = rng.integers(0, n, n)
    np.add.at(counts[0], picks, 1)
    # the resample materialised with every negative cut to its window on the whole set, scored as whole clips
    ends = matched_windows(labels, toas, np.full(n, 5.0), np.full(n, 20))
    cut = [scores[i][: ends[i]] if labels[i] == 0 else scores[i] for i in picks]
    direct = evaluate(cut, labels[picks], toas[picks], 5.0, protocol="corrected", negatives="whole")
    got = tables.metrics(counts)
    for key in ("auc_video", "ap", "mtta", "tta_fpr10"):
        assert got[key][0] == pytest.approx(direct[key], abs=1e-9), key
    boot = evaluate(list(scores), labels, toas, 5.0, protocol="corrected", negatives="matched", bootstrap=20)
    assert boot["auc_video_ci_low"] <= boot["auc_video_ci_high"]
    assert _prepare(list(scores), labels, toas, 5.0).ends is None  # windows are fixed only where asked
