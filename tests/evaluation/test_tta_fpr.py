"""Lead time at a fixed false-alarm rate (``tta_fpr10`` / ``recall_fpr10`` of the ``corrected`` protocol), worked
out by hand on tiny dumps.

A negative alarms at th when one of its steps is >= th; FPR(th) = alarming negatives / negatives. The operating
point is the lowest candidate threshold (a distinct score > 0 of the scored frames, or +inf) with FPR <= fpr.
Lead = (toa - first pre-accident step >= th) / fps seconds; a miss counts 0 s and stays in the mean.
"""

import json

import numpy as np
import pytest

from drive.evaluation.protocols import describe, evaluate, fpr_suffix

# ----------------------------------------------------------------------------------------------------------------
# Dataset F: 3 positives, 5 negatives, 5 steps each, fps 2.
#   step:          0     1     2     3     4
#   p0 pos toa 4   0.2   0.5   0.7   0.9  |0.95        scored 0.2 0.5 0.7 0.9
#   p1 pos toa 3   0.1   0.3   0.6  |0.8   0.9         scored 0.1 0.3 0.6 (0.8 comes after the accident)
#   p2 pos toa 5   0.4   0.2   0.3   0.45  0.35 |      scored all five (toa = T)
#   n0 neg         0.1   0.2   0.3   0.2   0.1         max 0.3
#   n1 neg         0.5   0.4   0.3   0.2   0.1         max 0.5
#   n2 neg         0.05  0.1   0.15  0.2   0.25        max 0.25
#   n3 neg         0.65  0.1   0.1   0.1   0.1         max 0.65
#   n4 neg         0.2   0.2   0.2   0.2   0.2         max 0.2
# Negative maxima, sorted: 0.2, 0.25, 0.3, 0.5, 0.65. FPR(th) = #{max >= th} / 5.
# ----------------------------------------------------------------------------------------------------------------
F = np.array(
    [
        [0.2, 0.5, 0.7, 0.9, 0.95],
        [0.1, 0.3, 0.6, 0.8, 0.9],
        [0.4, 0.2, 0.3, 0.45, 0.35],
        [0.1, 0.2, 0.3, 0.2, 0.1],
        [0.5, 0.4, 0.3, 0.2, 0.1],
        [0.05, 0.1, 0.15, 0.2, 0.25],
        [0.65, 0.1, 0.1, 0.1, 0.1],
        [0.2, 0.2, 0.2, 0.2, 0.2],
    ]
)
F_LABELS = [1, 1, 1, 0, 0, 0, 0, 0]
F_TOAS = [4, 3, 5, -1, -1, -1, -1, -1]
F_FPS = 2.0


def test_tta_fpr10_by_hand():
    # fpr = 0.1 with 5 negatives: 1/5 = 0.2 > 0.1, so no negative may alarm: th > 0.65. The lowest candidate above
    # 0.65 is 0.7 (p0 step 2). At 0.7: p0 alarms at step 2 -> (4 - 2) / 2 = 1.0 s; p1's pre-accident maximum is
    # 0.6 (its 0.8 is at toa): miss, 0 s; p2's maximum is 0.45: miss. tta = (1.0 + 0 + 0) / 3 = 1/3 s,
    # recall 1/3.
    result = evaluate(F, F_LABELS, F_TOAS, F_FPS)
    assert result["tta_fpr10"] == pytest.approx(1 / 3, abs=1e-12)
    assert result["recall_fpr10"] == pytest.approx(1 / 3, abs=1e-12)
    json.dumps(result, allow_nan=False)


def test_tta_at_other_false_alarm_rates_by_hand():
    # fpr = 0.2: one negative may alarm (1/5 = 0.2 <= 0.2, the boundary is admissible): FPR(th) = 1/5 for th in
    # (0.5, 0.65] (n3 only). Lowest candidate above 0.5: 0.6 (p1 step 2). At 0.6: p0 step 2 (0.7) -> 1.0 s; p1
    # step 2 (0.6) -> (3 - 2) / 2 = 0.5 s; p2 miss. tta = 1.5 / 3 = 0.5 s, recall 2/3.
    r20 = evaluate(F, F_LABELS, F_TOAS, F_FPS, fpr=0.2)
    assert "tta_fpr10" not in r20
    assert r20["tta_fpr20"] == pytest.approx(0.5, abs=1e-12)
    assert r20["recall_fpr20"] == pytest.approx(2 / 3, abs=1e-12)
    # fpr = 0.4: two may alarm: th in (0.3, 0.5] (n1, n3). Lowest candidate above 0.3: 0.35 (p2 step 4). At 0.35:
    # p0 step 1 (0.5) -> (4 - 1) / 2 = 1.5 s; p1 step 2 (0.6) -> 0.5 s; p2 step 0 (0.4) -> (5 - 0) / 2 = 2.5 s.
    # tta = 4.5 / 3 = 1.5 s, recall 1.
    r40 = evaluate(F, F_LABELS, F_TOAS, F_FPS, fpr=0.4)
    assert r40["tta_fpr40"] == pytest.approx(1.5, abs=1e-12)
    assert r40["recall_fpr40"] == pytest.approx(1.0, abs=1e-12)
    # The other metrics do not depend on the option.
    base = evaluate(F, F_LABELS, F_TOAS, F_FPS)
    assert {k: v for k, v in r40.items() if "fpr" not in k} == {k: v for k, v in base.items() if "fpr" not in k}


def test_no_negative_alarms_at_the_lowest_score():
    # Negatives score 0 everywhere (0 never alarms): FPR = 0 at every candidate, so the lowest candidate, the
    # smallest score 0.3, is the operating point. Every positive alarms at step 0 (0.3 and 0.6 are >= 0.3):
    # leads 3 / 2 = 1.5 s and 2 / 2 = 1.0 s; tta = 1.25 s, recall 1.
    scores = [np.array([0.3, 0.5, 0.9, 0.2]), np.array([0.6, 0.3, 0.4]), np.zeros(4), np.zeros(3)]
    result = evaluate(scores, [1, 1, 0, 0], [3, 2, -1, -1], 2.0)
    assert result["tta_fpr10"] == pytest.approx(1.25, abs=1e-12)
    assert result["recall_fpr10"] == 1.0


def test_every_negative_alarms_below_infinity():
    # Each negative reaches 1.0, the top score: at every finite candidate all negatives alarm (FPR 1), so only
    # +inf is admissible and nothing alarms, however early the positives rise: tta 0, recall 0.
    scores = [np.array([0.9, 0.95, 0.99, 1.0]), np.array([0.8, 0.9, 0.9]), np.array([0.1, 1.0, 0.1, 0.1]),
              np.array([1.0, 0.2, 0.2])]
    result = evaluate(scores, [1, 1, 0, 0], [3, 3, -1, -1], 2.0, fpr=0.9)
    assert result["tta_fpr90"] == 0.0 and result["recall_fpr90"] == 0.0
    # The same with one negative of five holding the top score at fpr = 0.1: one alarm is already 20%.
    result = evaluate(np.vstack([F[:7], [1.0, 0, 0, 0, 0]]), F_LABELS, F_TOAS, F_FPS)
    assert result["tta_fpr10"] == 0.0 and result["recall_fpr10"] == 0.0
    # All scores 0: no threshold at all, only +inf.
    zero = evaluate(np.zeros((4, 5)), [1, 1, 0, 0], [2, 4, -1, -1], 1.0)
    assert zero["tta_fpr10"] == 0.0 and zero["recall_fpr10"] == 0.0


def test_ties_with_a_negative_alarm():
    # th = 0.5 is every negative's maximum: a score equal to the threshold alarms (>=), so FPR(0.5) = 1 and the
    # operating point is the next candidate, 0.6. p0 peaks at exactly 0.5 before the accident: a miss. p1 reaches
    # 0.6 at step 1: (4 - 1) / 2 = 1.5 s. A positive with toa = 0 has no scored step: a miss that still counts.
    # tta = (0 + 1.5 + 0) / 3 = 0.5 s, recall 1/3.
    scores = [np.array([0.5, 0.5, 0.5, 0.9]), np.array([0.2, 0.6, 0.6, 0.6, 0.6]), np.array([0.9, 0.9]),
              np.array([0.5, 0.1]), np.array([0.5, 0.5, 0.5])]
    result = evaluate(scores, [1, 1, 1, 0, 0], [3, 4, 0, -1, -1], 2.0)
    assert result["tta_fpr10"] == pytest.approx(0.5, abs=1e-12)
    assert result["recall_fpr10"] == pytest.approx(1 / 3, abs=1e-12)


def test_per_clip_rates_and_agreement_with_a_direct_sweep():
    # Random dumps with many ties (scores on a 0.05 grid) and per-clip fps, against a threshold-by-threshold loop.
    rng = np.random.default_rng(3)
    for _ in range(20):
        n, t = 14, 6
        labels = np.r_[np.ones(6, int), np.zeros(8, int)]
        toas = np.where(labels == 1, rng.integers(0, t + 1, n), -1)
        fps = rng.choice([2.0, 3.0, 5.0], n)
        scores = np.round(rng.random((n, t)) * 20) / 20
        for fpr in (0.1, 0.25, 0.5):
            result = evaluate(scores, labels, toas, fps, fpr=fpr, negatives="whole")
            expected = (0.0, 0.0)
            scored = [s[:a] if y else s for s, y, a in zip(scores, labels, toas, strict=True)]
            for th in np.unique(np.concatenate(scored)):
                alarms = np.mean([s.max() >= th for s, y in zip(scores, labels, strict=True) if not y])
                if th > 0 and alarms <= fpr:
                    leads = [(a - np.flatnonzero(s[:a] >= th)[0]) / f if (s[:a] >= th).any() else 0.0
                             for s, y, a, f in zip(scores, labels, toas, fps, strict=True) if y]
                    expected = (float(np.mean(leads)), float(np.mean(np.array(leads) > 0)))
                    break
            key = fpr_suffix(fpr)
            assert result[f"tta_fpr{key}"] == pytest.approx(expected[0], abs=1e-12)
            assert result[f"recall_fpr{key}"] == pytest.approx(expected[1], abs=1e-12)


def test_bootstrap_covers_the_new_keys():
    result = evaluate(F, F_LABELS, F_TOAS, F_FPS, bootstrap=40, seed=1)
    for key in ("tta_fpr10", "recall_fpr10"):
        assert result[f"{key}_ci_low"] <= result[f"{key}_ci_high"]
    assert 0.0 <= result["recall_fpr10_ci_low"] and result["recall_fpr10_ci_high"] <= 1.0
    assert "tta_fpr25_ci_high" in evaluate(F, F_LABELS, F_TOAS, F_FPS, bootstrap=10, fpr=0.25)


@pytest.mark.parametrize("bad", [0, 1, 0.0, 1.0, -0.1, 1.5, True, "0.1", None, float("nan")])
def test_fpr_option_is_validated(bad):
    with pytest.raises(ValueError, match="fpr must be a number in"):
        evaluate(F, F_LABELS, F_TOAS, F_FPS, fpr=bad)


def test_fpr_is_an_option_of_corrected_only():
    with pytest.raises(ValueError, match="takes no option fpr"):
        evaluate(F, F_LABELS, [4, 3, 4, -1, -1, -1, -1, -1], F_FPS, protocol="drive2021", fpr=0.1)


def test_key_suffix_and_definition():
    assert [fpr_suffix(f) for f in (0.1, 0.05, 0.025, 0.07, 0.5)] == ["10", "5", "2_5", "7", "50"]
    text = describe("corrected")
    assert "tta_fpr10" in text and "recall_fpr10" in text and "lowest" in text
    assert "misses count 0 s in ``mtta``" in text and "TTA counts misses as 0 s" in text
