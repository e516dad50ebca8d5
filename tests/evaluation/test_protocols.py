"""Golden tests of drive.evaluation.protocols on tiny score dumps worked out by hand.

Scores sit off the 0.1 grid (0.05, 0.15, ...) so that the 11 DRIVE thresholds (1e-6, 0.1, 0.2, 0.30000000000000004,
..., 0.999999) and the 0.001 UString grid never fall on a score. "pairs" counts (positive, negative) pairs with the
positive ranked higher, ties counting 1/2. Fractions are exact; the asserts use approx.
"""

import json
from fractions import Fraction as Fr

import numpy as np
import pytest

from drive.evaluation.protocols import PROTOCOLS, describe, evaluate
from drive.evaluation.protocols.introsort import classic_argsort

ALL = ("corrected", "drive2021", "ustring2020", "dsa2016")


def approx(x):
    return pytest.approx(float(x), abs=1e-12)


def check(result, expected):
    for key, value in expected.items():
        assert result[key] == approx(value), key


# ----------------------------------------------------------------------------------------------------------------
# Dataset A: 5 clips of 6 steps, fps 2 (so T / fps = 3 s). v1 never reaches 0.5; v2 alarms at 0.5 only after toa.
#   step:        0     1     2     3     4     5
#   v0 pos toa 4 0.15  0.25  0.65  0.85 |0.95  0.75       ("|" = toa)
#   v1 pos toa 3 0.05  0.15  0.25 |0.35  0.25  0.15
#   v2 pos toa 2 0.25  0.35 |0.45  0.75  0.95  0.85
#   v3 neg       0.15  0.25  0.65  0.35  0.25  0.15
#   v4 neg       0.05  0.15  0.15  0.25  0.35  0.45
# ----------------------------------------------------------------------------------------------------------------
A = np.array(
    [
        [0.15, 0.25, 0.65, 0.85, 0.95, 0.75],
        [0.05, 0.15, 0.25, 0.35, 0.25, 0.15],
        [0.25, 0.35, 0.45, 0.75, 0.95, 0.85],
        [0.15, 0.25, 0.65, 0.35, 0.25, 0.15],
        [0.05, 0.15, 0.15, 0.25, 0.35, 0.45],
    ]
)
A_LABELS = [1, 1, 1, 0, 0]
A_TOAS = [4, 3, 2, -1, -1]
A_FPS = 2.0


def test_drive2021_dataset_a():
    # Post-onset frames of positives (pred[toa:]): v0 {0.95, 0.75}, v1 {0.35, 0.25, 0.15}, v2 {0.45, 0.75, 0.95,
    # 0.85}: 9 frames, sorted 0.15 0.25 0.35 0.45 0.75 0.75 0.85 0.95 0.95.
    # Negative frames (all 12): 0.05, 0.15 x4, 0.25 x3, 0.35 x2, 0.45, 0.65.
    #   th        TP  FP  P       R
    #   1e-6       9  12  9/21    1
    #   0.1        9  11  9/20    1
    #   0.2        8   7  8/15    8/9
    #   0.3        7   4  7/11    7/9
    #   0.4        6   2  3/4     6/9
    #   0.5        5   1  5/6     5/9
    #   0.6        5   1  5/6     5/9
    #   0.7        5   0  1       5/9
    #   0.8        3   0  1       3/9
    #   0.9        2   0  1       2/9
    #   0.999999   0   0  0 (undefined) and R forced to 0 (B22)
    # Unique recalls 0, 2/9, 1/3, 5/9, 2/3, 7/9, 8/9, 1; the smallest (0) is dropped. Group precisions: 1, 1,
    # max(5/6, 5/6, 1) = 1, 3/4, 7/11, 8/15, and the last group (R = 1) takes its first point, th = 1e-6: 3/7
    # (its max would be 9/20).
    # AP = 1 * 2/9 + 1 * 1/9 + 1 * 2/9 + (1 + 3/4)/2 * 1/9 + (3/4 + 7/11)/2 * 1/9 + (7/11 + 8/15)/2 * 1/9
    #      + (8/15 + 3/7)/2 * 1/9 = 35269/41580 ~ 0.8482
    ap = (
        Fr(2, 9) + Fr(1, 9) + Fr(2, 9) + Fr(7, 8) / 9 + (Fr(3, 4) + Fr(7, 11)) / 18 + (Fr(7, 11) + Fr(8, 15)) / 18
        + (Fr(8, 15) + Fr(3, 7)) / 18
    )  # fmt: skip
    assert ap == Fr(35269, 41580)
    # v-AUC (B8): positives max(pred[toa:]) = 0.95, 0.35, 0.95; negatives their LAST frame = 0.15, 0.45.
    # pairs: 0.95 beats both (2), 0.35 beats 0.15 only (1), 0.95 (2): 5/6. (With the max over all frames the
    # negatives would score 0.65 and 0.45 and v-AUC would be 4/6.)
    # f-AUC: 9 positive frames x 12 negative frames = 108 pairs; per positive frame (# below + ties/2):
    # 0.15: 1 + 4/2 = 3; 0.25: 5 + 3/2; 0.35: 8 + 2/2; 0.45: 10 + 1/2; 0.75, 0.75, 0.85, 0.95, 0.95: 12 each.
    # Sum 3 + 6.5 + 9 + 10.5 + 60 = 89 -> 89/108.
    # mTTA@0.5 (B23): v0 first >= 0.5 at step 2: max(4/2 - 2/2, 0) = 1.0 s; v1 never >= 0.5: left out;
    # v2 first >= 0.5 at step 3, after toa = 2: max(1.0 - 1.5, 0) = 0, kept. (1 + 0) / 2 = 0.5 s.
    result = evaluate(A, A_LABELS, A_TOAS, A_FPS, protocol="drive2021")
    check(result, {"ap": ap, "p05": Fr(5, 6), "r05": Fr(5, 9), "auc_video": Fr(5, 6), "auc_frame": Fr(89, 108)})
    check(result, {"mtta": 0.5})
    assert result["protocol"] == "drive2021" and result["n_videos"] == 5 and result["n_positives"] == 3
    assert set(result) == {"protocol", "n_videos", "n_positives", "ap", "p05", "r05", "auc_video", "auc_frame", "mtta"}


def test_corrected_dataset_a():
    # Scored frames: v0 steps 0-3 (0.15 0.25 0.65 0.85), v1 steps 0-2 (0.05 0.15 0.25), v2 steps 0-1 (0.25 0.35),
    # negatives all. Video scores: v0 0.85, v1 0.25, v2 0.35, v3 0.65, v4 0.45.
    # auc_video: only 0.85 beats the negatives (2 pairs of 6): 1/3.
    # ap (sklearn, descending 0.85 P, 0.65 N, 0.45 N, 0.35 P, 0.25 P): recall steps of 1/3 at precisions 1, 2/4, 3/5:
    # 1/3 * (1 + 1/2 + 3/5) = 7/10.
    # auc_frame: 9 positive frames (0.05, 0.15 x2, 0.25 x3, 0.35, 0.65, 0.85) x the 12 negative frames:
    # 0.05: 0 + 1/2; 0.15: 1 + 4/2 = 3 (x2); 0.25: 5 + 3/2 = 6.5 (x3); 0.35: 8 + 1; 0.65: 11 + 1/2; 0.85: 12.
    # Sum 0.5 + 6 + 19.5 + 9 + 11.5 + 12 = 58.5 -> 58.5/108 = 13/24.
    # Sweep over the distinct scores 0.05 0.15 0.25 0.35 0.45 0.65 0.85; lead = (toa - first alarm) / 2 s:
    #   th     v0    v1    v2    recall  alarmed negs  precision  TTA (mean over the 3 positives)
    #   0.05   2.0   1.5   1.0   1       2             3/5        4.5/3 = 1.5
    #   0.15   2.0   1.0   1.0   1       2             3/5        4/3
    #   0.25   1.5   0.5   1.0   1       2             3/5        1.0
    #   0.35   1.0   miss  0.5   2/3     2             1/2        0.5
    #   0.45   1.0   miss  miss  1/3     2             1/3        1/3
    #   0.65   1.0   miss  miss  1/3     1             1/2        1/3
    #   0.85   0.5   miss  miss  1/3     0             1          1/6
    # Best TTA per recall level: 1/3 -> 1/3, 2/3 -> 0.5, 1 -> 1.5. mtta = (1/3 + 0.5 + 1.5) / 3 = 7/9 s.
    # tta_r80: between (2/3, 0.5) and (1, 1.5): 0.5 + (0.8 - 2/3) / (1/3) * 1.0 = 0.9 s.
    # p_at_r80: thresholds with recall >= 0.8 all have precision 3/5.
    # tta05: v0 first pre-accident frame >= 0.5 is step 2 -> 1.0 s; v1 no alarm; v2's alarm is after toa (miss).
    # (1.0 + 0 + 0) / 3 = 1/3 s. p05/r05: video scores >= 0.5: v0 (TP), v3 (FP): 1/2 and 1/3.
    result = evaluate(A, A_LABELS, A_TOAS, A_FPS, negatives="whole")  # the default protocol
    assert result["protocol"] == "corrected"
    check(result, {"ap": Fr(7, 10), "auc_video": Fr(1, 3), "auc_frame": Fr(13, 24)})
    check(result, {"mtta": Fr(7, 9), "tta_r80": 0.9, "p_at_r80": Fr(3, 5)})
    check(result, {"tta05": Fr(1, 3), "p05": Fr(1, 2), "r05": Fr(1, 3)})


def test_ustring2020_dataset_a():
    # Same scored frames as "corrected"; min score 0.05, thresholds 0.050, 0.051, ..., 0.999.
    # First TP step per video: v0 (toa 4) 0 for th <= 0.15, 1 up to 0.25, 2 up to 0.65, 3 up to 0.85;
    # v1 (toa 3) 0 / 1 / 2 up to 0.05 / 0.15 / 0.25; v2 (toa 2) 0 up to 0.25, 1 up to 0.35.
    #   th in           TP  predicted  P     R     Time = 1 - mean(t_i / toa_i)
    #   {0.05}          3   5          3/5   1     1 - 0 = 1
    #   (0.05, 0.15]    3   5          3/5   1     1 - (0 + 1/3 + 0)/3 = 8/9
    #   (0.15, 0.25]    3   5          3/5   1     1 - (1/4 + 2/3 + 0)/3 = 25/36
    #   (0.25, 0.35]    2   4          1/2   2/3   1 - (2/4 + 1/2)/2 = 1/2
    #   (0.35, 0.45]    1   3          1/3   1/3   1 - 2/4 = 1/2
    #   (0.45, 0.65]    1   2          1/2   1/3   1/2
    #   (0.65, 0.85]    1   1          1     1/3   1 - 3/4 = 1/4
    #   above 0.85: no predicted positive, skipped
    # 801 kept thresholds but 21 evaluated frames: the reference would fail (IndexError), so the module keeps every
    # point and sorts them stably (see the protocol's choices): the last group's first point is th = 0.05.
    # Groups: R 1/3 -> P 1, Time 1/2; R 2/3 -> P 1/2, Time 1/2; R 1 (last, first point th = 0.05) -> P 3/5, Time 1.
    # AP = 1 * 1/3 + (1 + 1/2)/2 * 1/3 + (1/2 + 3/5)/2 * 1/3 = 1/3 + 1/4 + 11/60 = 23/30.
    # mTTA = mean(1/2, 1/2, 1) * 3 s = 2.0 s (corrected gives 7/9 s on the same dump).
    # TTA@R80: |R - 0.8| = 0.47, 0.13, 0.2 -> R = 2/3, Time 1/2 -> 1.5 s. P@R80: first R >= 0.8 is 1 -> 3/5.
    result = evaluate(A, A_LABELS, A_TOAS, A_FPS, protocol="ustring2020")
    check(result, {"ap": Fr(23, 30), "mtta": 2.0, "tta_r80": 1.5, "p_at_r80": Fr(3, 5)})
    assert set(result) == {"protocol", "n_videos", "n_positives", "ap", "mtta", "tta_r80", "p_at_r80",
                           "n_negative_tps"}
    assert result["n_negative_tps"] == 0  # the smallest score is 0.05: no negative is a TP


def test_ustring2020_last_group_point_is_the_reference_argsort_pick():
    # UString's evaluation() on a dump it accepts (fewer kept thresholds than evaluated frames). Scores sit in
    # [0.990, 1.0) so that its fixed 0.001 grid has few thresholds: score = 0.990 + u / 1000, u given below, the
    # grid is th_k = 0.990 + k / 1000, k = 0 .. 10 (NumPy's arange gives 11 values, the last ~1.0), and a half-unit
    # u never equals a threshold. fps 2, T = 6: total_seconds = 3.
    #   step:      0    1    2    3  | 4    5
    #   p0 toa 4   0.5  2.5  4.5  6.5 | 8.5  3.5
    #   p1 toa 4   1.5  0.5  3.5  0.5 | 9.5  0.5
    #   n0         0    1.5  2.5  1.5  0.5  0.5     (min score u = 0: the grid starts at 0.990 = th_0 exactly)
    #   n1         5.5  5.5  5.5  5.5  5.5  5.5     (all scores equal)
    u = np.array(
        [
            [0.5, 2.5, 4.5, 6.5, 8.5, 3.5],
            [1.5, 0.5, 3.5, 0.5, 9.5, 0.5],
            [0.0, 1.5, 2.5, 1.5, 0.5, 0.5],
            [5.5, 5.5, 5.5, 5.5, 5.5, 5.5],
        ]
    )
    scores = 0.990 + u / 1000
    # Evaluated frames: p0 and p1 their 4 pre-accident frames, n0 and n1 all 6: n_frames = 20, the length of the
    # reference's zero-initialised Precision / Recall / Time arrays.
    # First step with u >= k: p0 0 (k = 0), 1 (k 1-2), 2 (k 3-4), 3 (k 5-6), none from k = 7 (max 6.5);
    # p1 0 (k 0-1), 2 (k 2-3), none from k = 4 (max 3.5). n0 alarms for k <= 2 (max 2.5), n1 for k <= 5.
    #   k   TP  predicted  P     R     Time = 1 - mean over TP videos of (first step / toa)
    #   0   2   4          1/2   1     1 - (0/4 + 0/4)/2 = 1
    #   1   2   4          1/2   1     1 - (1/4 + 0/4)/2 = 7/8
    #   2   2   4          1/2   1     1 - (1/4 + 2/4)/2 = 5/8
    #   3   2   3          2/3   1     1 - (2/4 + 2/4)/2 = 1/2
    #   4   1   2          1/2   1/2   1 - 2/4 = 1/2
    #   5   1   2          1/2   1/2   1 - 3/4 = 1/4
    #   6   1   1          1     1/2   1/4
    #   7-10: no video predicted positive (Tp_Fp = 0): `continue`, no row written.
    # Rows 0-6 hold these points in threshold order, rows 7-19 stay 0.
    recall_rows = np.array([1, 1, 1, 1, 1 / 2, 1 / 2, 1 / 2] + [0] * 13)
    precision_rows = [Fr(1, 2), Fr(1, 2), Fr(1, 2), Fr(2, 3)]
    time_rows = [Fr(1), Fr(7, 8), Fr(5, 8), Fr(1, 2)]
    # np.argsort(Recall) (default kind) puts the 13 zero rows first, then rows 4-6 (R = 1/2), then rows 0-3 (R = 1).
    # np.unique(..., return_index=1)[1][1:] drops the zero group. Group R = 1/2 takes its max: P 1, Time 1/2.
    # The last group (R = 1) takes its FIRST row in argsort order, and the default sort is not stable.
    # The classic introsort (argsort="introsort", the default): pivot R = 0 (the median of rows 0, 9, 19: row 19),
    # positions 1-8 swapped with 17-10, the pivot at 9; the right part (rows 8, 7, 6, 5, 4, 3, 2, 1, 18, 0) is
    # insertion-sorted (stable): zeros 8, 7, 18, halves 6, 5, 4, ones 3, 2, 1, 0. So row 3 comes first.
    assert classic_argsort(recall_rows)[13 + 3] == 3
    # argsort="numpy" asks this NumPy on the reference's very array, as the reference does: its tie order is NumPy's
    # (SIMD sorting networks on recent x86 CPUs). A stable order would give row 0 (P 1/2, Time 1).
    for argsort, last in (("introsort", 3), ("numpy", int(np.argsort(recall_rows)[13 + 3]))):
        assert last in (0, 1, 2, 3)
        p_last, t_last = precision_rows[last], time_rows[last]
        # AP = P_0 R_0 + (P_0 + P_1)/2 (R_1 - R_0) = 1 * 1/2 + (1 + p_last)/2 * 1/2 (row 3: 11/12; row 0: 7/8).
        ap = Fr(1, 2) + (1 + p_last) / 2 * Fr(1, 2)
        # mTTA = mean(1/2, t_last) * 3 s (row 3: 1.5 s; row 0: 2.25 s).
        mtta = (Fr(1, 2) + t_last) / 2 * 3
        # TTA@R80: |1/2 - 0.8| = 0.3 > |1 - 0.8| = 0.2 -> R = 1: t_last * 3 s. P@R80: first R >= 0.8 is 1 -> p_last.
        result = evaluate(scores, [1, 1, 0, 0], [4, 4, -1, -1], 2.0, protocol="ustring2020", argsort=argsort)
        check(result, {"ap": ap, "mtta": mtta, "tta_r80": t_last * 3, "p_at_r80": p_last})


def test_dsa2016_dataset_a():
    # toa ignored; every clip cut to 90 steps (all 6 here); thresholds = the 30 values, one row each, ascending:
    # rows 0-1 0.05, 2-8 0.15, 9-15 0.25, 16-19 0.35, 20-21 0.45, 22-23 0.65, 24-25 0.75, 26-27 0.85, 28-29 0.95.
    # Positive maxima 0.95 (v0), 0.35 (v1), 0.95 (v2); negative maxima 0.65, 0.45.
    # First step >= th: v0 0/1/2/3/4 for th <= 0.15/0.25/0.65/0.85/0.95; v1 0/1/2/3 for 0.05/0.15/0.25/0.35;
    # v2 0/1/2/3/4 for <= 0.25/0.35/0.45/0.75/0.95.
    #   th     TP  pred  P     R     steps (v0, v1, v2)   Time = 1 - mean(step / 90)
    #   0.05   3   5     3/5   1     0 0 0                1
    #   0.15   3   5     3/5   1     0 1 0                1 - 1/270
    #   0.25   3   5     3/5   1     1 2 0                89/90
    #   0.35   3   5     3/5   1     2 3 1                88/90
    #   0.45   2   4     1/2   2/3   2 - 2                88/90
    #   0.65   2   3     2/3   2/3   2 - 3                87.5/90
    #   0.75   2   2     1     2/3   3 - 3                87/90
    #   0.85   2   2     1     2/3   3 - 4                86.5/90
    #   0.95   2   2     1     2/3   4 - 4                86/90
    # Rows 0-19 have R = 1, rows 20-29 R = 2/3. The classic introsort (30 > 16 rows: one partition) takes the
    # median of rows 0, 14, 29 as pivot (R = 1, row 0 after the compare-and-swaps), swaps positions 1-13 with
    # 27-15 pairwise and puts the pivot at 15; the left part (rows 29, 27 ... 20, 19 ... 15, 28) is insertion-sorted
    # (stable), so row 19 (th = 0.35) is the first R = 1 row; a stable sort would give row 0 (th = 0.05).
    recall_rows = np.where(np.arange(30) < 20, 1.0, 2 / 3)
    assert classic_argsort(recall_rows)[10] == 19 and recall_rows[classic_argsort(recall_rows)[9]] == 2 / 3
    # Groups: R 2/3 -> P 1, Time 88/90; R 1 (last, its first row th = 0.35) -> P 3/5, Time 88/90.
    # AP = 1 * 2/3 + (1 + 3/5)/2 * 1/3 = 14/15; mTTA = (88/90 + 88/90)/2 * 5 s = 44/9 s;
    # TTA@R80: |2/3 - 0.8| = 0.13 < 0.2 -> 88/90 * 5 = 44/9 s.
    result = evaluate(A, A_LABELS, A_TOAS, A_FPS, protocol="dsa2016")
    check(result, {"ap": Fr(14, 15), "mtta": Fr(44, 9), "tta_r80": Fr(44, 9)})
    # With n_frames=6, total_seconds=3: the R 2/3 group's best Time is at th = 0.45, 1 - 2/6 = 2/3; R 1 takes
    # th = 0.35: 1 - (2 + 3 + 1)/(3 * 6) = 2/3. mTTA = 2/3 * 3 = 2.0 s, TTA@R80 = 2.0 s. AP does not depend on it.
    result = evaluate(A, A_LABELS, A_TOAS, A_FPS, protocol="dsa2016", n_frames=6, total_seconds=3.0)
    check(result, {"ap": Fr(14, 15), "mtta": 2.0, "tta_r80": 2.0})
    assert set(result) == {"protocol", "n_videos", "n_positives", "ap", "mtta", "tta_r80"}


# ----------------------------------------------------------------------------------------------------------------
# Dataset B: clips of different lengths, per-clip fps, and a positive with toa = 0.
#   v0 pos toa 0, fps 2:  |0.85 0.95 0.95 0.75
#   v1 pos toa 3, fps 4:   0.15 0.55 0.35 |0.65 0.45
#   v2 neg,       fps 2:   0.25 0.15 0.35 0.25 0.15 0.05
#   v3 neg,       fps 2:   0.45 0.15 0.15 0.65
# Negative frames (10): 0.05, 0.15 x4, 0.25 x2, 0.35, 0.45, 0.65.
# ----------------------------------------------------------------------------------------------------------------
B = [
    np.array([0.85, 0.95, 0.95, 0.75]),
    np.array([0.15, 0.55, 0.35, 0.65, 0.45]),
    np.array([0.25, 0.15, 0.35, 0.25, 0.15, 0.05]),
    np.array([0.45, 0.15, 0.15, 0.65]),
]
B_LABELS = [1, 1, 0, 0]
B_TOAS = [0, 3, -1, -1]
B_FPS = [2.0, 4.0, 2.0, 2.0]


def test_corrected_ragged_toa0():
    # v0 (toa 0) has no pre-accident frame: video score 0, never detected. v1 scored on 0.15 0.55 0.35 -> 0.55.
    # Video scores 0, 0.55 | 0.35, 0.65. auc_video: 0.55 > 0.35 only: 1/4.
    # ap: descending 0.65 N, 0.55 P, 0.35 N, 0 P: recall 1/2 at precision 1/2, then 1 at 2/4: 1/2*1/2 + 1/2*1/2 = 1/2.
    # auc_frame: v1's 3 frames x 10 negative frames: 0.15: 1 + 4/2 = 3; 0.55: 9; 0.35: 7 + 1/2. 19.5/30 = 13/20.
    # Sweep: v1 (fps 4) leads (3 - 0)/4 = 0.75 s for th <= 0.15, (3 - 1)/4 = 0.5 s up to 0.55, miss above.
    # Recall is 1/2 up to 0.55 (v0 never counts), 0 at 0.65. Best TTA at recall 1/2: 0.75 / 2 = 0.375 s -> mtta.
    # Recall never reaches 0.8: tta_r80 = p_at_r80 = 0. tta05: v1 alarms at step 1 -> 0.5 s, /2 positives = 0.25.
    # p05/r05: video scores >= 0.5 are v1 (TP) and v3 (FP): 1/2, 1/2.
    result = evaluate(B, B_LABELS, B_TOAS, B_FPS, protocol="corrected", negatives="whole")
    check(result, {"ap": 0.5, "auc_video": 0.25, "auc_frame": Fr(13, 20), "mtta": 0.375})
    check(result, {"tta_r80": 0.0, "p_at_r80": 0.0, "tta05": 0.25, "p05": 0.5, "r05": 0.5})


def test_drive2021_ragged_toa0():
    # Post-onset positive frames: v0 all four (toa 0): 0.85 0.95 0.95 0.75; v1 steps 3-4: 0.65 0.45. 6 frames.
    #   th        TP  FP  P      R
    #   1e-6       6  10  3/8    1
    #   0.1        6   9  2/5    1
    #   0.2        6   5  6/11   1
    #   0.3        6   3  2/3    1
    #   0.4        6   2  3/4    1
    #   0.5        5   1  5/6    5/6
    #   0.6        5   1  5/6    5/6
    #   0.7        4   0  1      2/3
    #   0.8        3   0  1      1/2
    #   0.9        2   0  1      1/3
    #   0.999999   0   0  0      0
    # Groups after dropping R = 0: 1/3 -> 1, 1/2 -> 1, 2/3 -> 1, 5/6 -> 5/6, 1 -> first point 3/8 (max would be 3/4).
    # AP = 1/3 + 1/6 + 1/6 + (1 + 5/6)/2 * 1/6 + (5/6 + 3/8)/2 * 1/6 = 2/3 + 11/72 + 29/288 = 265/288.
    # v-AUC: positives 0.95, 0.65; negatives' last frames 0.05, 0.65: 2 + 1 + 1/2 = 3.5 of 4 -> 7/8.
    # f-AUC: 6 x 10 pairs: 0.75 0.85 0.95 0.95 beat all (40), 0.65: 9 + 1/2, 0.45: 8 + 1/2 -> 58/60 = 29/30.
    # mTTA@0.5: v0 alarms at step 0, toa 0 s -> max(0 - 0, 0) = 0 (counted); v1 alarms at step 1 (fps 4):
    # 3/4 - 1/4 = 0.5 s. (0 + 0.5)/2 = 0.25 s.
    result = evaluate(B, B_LABELS, B_TOAS, B_FPS, protocol="drive2021")
    check(result, {"ap": Fr(265, 288), "p05": Fr(5, 6), "r05": Fr(5, 6), "auc_video": Fr(7, 8)})
    check(result, {"auc_frame": Fr(29, 30), "mtta": 0.25})


def test_ustring2020_ragged_needs_total_seconds():
    with pytest.raises(ValueError, match="total_seconds"):
        evaluate(B, B_LABELS, B_TOAS, B_FPS, protocol="ustring2020")
    with pytest.raises(ValueError, match="one fps"):
        evaluate(A, A_LABELS, A_TOAS, [2.0, 2.0, 2.0, 2.0, 4.0], protocol="ustring2020")
    # With total_seconds = 5: evaluated frames v0 none (toa 0), v1 0.15 0.55 0.35, v2 and v3 all; min 0.05.
    #   th in           TP  predicted  P     R     Time
    #   [0.05, 0.15]    1   3          1/3   1/2   1 - 0/3 = 1
    #   (0.15, 0.35]    1   3          1/3   1/2   1 - 1/3 = 2/3
    #   (0.35, 0.55]    1   2          1/2   1/2   2/3
    #   (0.55, 0.65]    0 TP: skipped; above 0.65 nothing predicted: skipped
    # One group R = 1/2, and it is the last: its first point (P 1/3, Time 1), not its max P 1/2 (501 kept
    # thresholds, 13 evaluated frames: no zero row, so the points are sorted stably and th = 0.05 comes first).
    # AP = 1/3 * 1/2 = 1/6; mTTA = 1 * 5 = 5 s; TTA@R80 = 5 s (the only point); P@R80 = 0 (recall never >= 0.8).
    result = evaluate(B, B_LABELS, B_TOAS, B_FPS, protocol="ustring2020", total_seconds=5.0)
    check(result, {"ap": Fr(1, 6), "mtta": 5.0, "tta_r80": 5.0, "p_at_r80": 0.0})


def test_dsa2016_ragged():
    # All clips shorter than 90 steps: whole clips, 19 rows. Sorted values: row 0 0.05, 1-5 0.15, 6-7 0.25,
    # 8-9 0.35, 10-11 0.45, 12 0.55, 13-14 0.65, 15 0.75, 16 0.85, 17-18 0.95. Positive maxima 0.95 (v0), 0.65 (v1);
    # negative maxima 0.35, 0.65. P is 1/2 for th <= 0.35, 2/3 for 0.45-0.65 (R 1), 1 for 0.75-0.95 (R 1/2).
    # Introsort of the 19 recalls: pivot R = 1 (the median of rows 0, 9, 18), positions 1-8 swapped with 16-9, the
    # pivot at 9; the left part (rows 18, 16, 15, 14, 13, 12, 11, 10, 17) is insertion-sorted: row 14 (th = 0.65) is
    # the first R = 1 row.
    order = classic_argsort(np.where(np.arange(19) < 15, 1.0, 0.5))
    assert order[:5].tolist() == [18, 16, 15, 17, 14]
    # Groups: R 1/2 -> P 1, Time max = 1 (v0 first step 0 up to 0.85); R 1 -> th 0.65: P 2/3, Time 1 - (0 + 3)/180.
    # AP = 1 * 1/2 + (1 + 2/3)/2 * 1/2 = 11/12. mTTA = (1 + 59/60)/2 * 5 = 119/24 s. TTA@R80: |1 - 0.8| <
    # |1/2 - 0.8| -> 59/60 * 5 = 59/12 s.
    result = evaluate(B, B_LABELS, B_TOAS, B_FPS, protocol="dsa2016")
    check(result, {"ap": Fr(11, 12), "mtta": Fr(119, 24), "tta_r80": Fr(59, 12)})
    # A stable order (what the module did before, and what some machines' np.argsort gives) would take row 0:
    # P 1/2, Time 1: AP 7/8, mTTA = TTA@R80 = 5 s.


def test_dsa2016_negative_on_top_keeps_recall_zero_group_in_ap_only():
    # n_frames 4, total_seconds 2. v0 pos 0.15 0.55 0.75 0.35; v1 pos 0.25 0.35 0.45 0.65; v2 neg 0.15 0.95 0.25 0.05.
    #   th     TP  pred  P     R     steps (v0, v1)  Time
    #   0.05   2   3     2/3   1     0 0             1
    #   0.15   2   3     2/3   1     0 0             1
    #   0.25   2   3     2/3   1     1 0             7/8
    #   0.35   2   3     2/3   1     1 1             3/4
    #   0.45   2   3     2/3   1     1 2             5/8
    #   0.55   2   3     2/3   1     1 3             1/2
    #   0.65   2   3     2/3   1     2 3             3/8
    #   0.75   1   2     1/2   1/2   2 -             1/2
    #   0.95   0   1     0     0     - -             undefined (NaN in the reference)
    # Groups (none dropped): R 0 -> P 0; R 1/2 -> P 1/2, Time 1/2; R 1 -> first point: P 2/3, Time 1.
    # AP = (0 + 1/2)/2 * 1/2 + (1/2 + 2/3)/2 * 1/2 = 1/8 + 7/24 = 5/12 (the R = 0 point pulls the first segment down).
    # mTTA over the groups with a time: (1/2 + 1)/2 * 2 = 1.5 s (the reference prints NaN). TTA@R80 -> R 1: 2 s.
    e = np.array([[0.15, 0.55, 0.75, 0.35], [0.25, 0.35, 0.45, 0.65], [0.15, 0.95, 0.25, 0.05]])
    result = evaluate(e, [1, 1, 0], [3, 4, -1], 1.0, protocol="dsa2016", n_frames=4, total_seconds=2.0)
    check(result, {"ap": Fr(5, 12), "mtta": 1.5, "tta_r80": 2.0})


# ----------------------------------------------------------------------------------------------------------------
# Dataset C: all scores zero (4 clips of 5 steps, fps 1; positives toa 2 and 4).
# ----------------------------------------------------------------------------------------------------------------
C = np.zeros((4, 5))
C_ARGS = (C, [1, 1, 0, 0], [2, 4, -1, -1], 1.0)


def test_all_zero_scores():
    # corrected: all video scores tie at 0 -> auc 0.5, sklearn AP = base rate 2/4; all frames tie -> auc_frame 0.5.
    # A score of 0 never alarms, so there is no threshold: mtta = tta_r80 = p_at_r80 = 0; nothing >= 0.5.
    check(
        evaluate(*C_ARGS, protocol="corrected"),
        {"ap": 0.5, "auc_video": 0.5, "auc_frame": 0.5, "mtta": 0, "tta_r80": 0, "p_at_r80": 0, "tta05": 0, "p05": 0,
         "r05": 0},
    )  # fmt: skip
    # drive2021: no frame reaches 1e-6: TP + FP = 0 at all 11 thresholds, P = R = 0; one unique recall (0), kept;
    # AP = 0 (R_0 = 0, no trapezoid). Ties everywhere: both AUCs 0.5. No alarm at 0.5: mTTA 0.
    check(
        evaluate(*C_ARGS, protocol="drive2021"),
        {"ap": 0, "p05": 0, "r05": 0, "auc_video": 0.5, "auc_frame": 0.5, "mtta": 0},
    )
    # ustring2020: min score 0, so the first threshold is 0 and 0 * label >= 0 makes all 4 videos TPs (the trap of
    # survey 3.1): P = 4/4 = 1, R = 4/2 = 2, every first step 0 -> Time 1. Every th > 0 predicts nothing: skipped.
    # AP = 1 * 2 = 2 (> 1!), mTTA = TTA@R80 = 1 * 5/1 s = 5 s, P@R80 = 1.
    check(evaluate(*C_ARGS, protocol="ustring2020"), {"ap": 2.0, "mtta": 5.0, "tta_r80": 5.0, "p_at_r80": 1.0})
    # dsa2016: every threshold is 0, and the reference skips thresholds equal to 0 (`length is not None and
    # Th == 0`, always true of its length): all 20 rows stay 0, one group R 0, P 0, Time 0: AP 0, mTTA 0, TTA 0.
    check(evaluate(*C_ARGS, protocol="dsa2016"), {"ap": 0.0, "mtta": 0.0, "tta_r80": 0.0})
    assert evaluate(*C_ARGS, protocol="ustring2020")["n_negative_tps"] == 2


def test_post_onset_versus_pre_accident():
    # A model that only recognises accidents after they happen (fps 1):
    #   v0 pos toa 3: 0.15 0.25 0.15 | 0.85 0.95 0.75
    #   v1 pos toa 2: 0.25 0.15 | 0.65 0.95 0.85 0.95
    #   v2 neg:       0.25 0.35 0.25 0.15 0.25 0.35
    #   v3 neg:       0.35 0.25 0.15 0.25 0.35 0.45
    d = np.array(
        [
            [0.15, 0.25, 0.15, 0.85, 0.95, 0.75],
            [0.25, 0.15, 0.65, 0.95, 0.85, 0.95],
            [0.25, 0.35, 0.25, 0.15, 0.25, 0.35],
            [0.35, 0.25, 0.15, 0.25, 0.35, 0.45],
        ]
    )
    args = (d, [1, 1, 0, 0], [3, 2, -1, -1], 1.0)
    # drive2021 (post-onset): positive frames 0.65 0.75 0.85 0.85 0.95 0.95 0.95; negatives 0.15 x2, 0.25 x5,
    # 0.35 x4, 0.45. P at 1e-6 / 0.1 / 0.2 / 0.3 / 0.4 = 7/19, 7/19, 7/17, 7/12, 7/8 (R 1), 1 from 0.5 on;
    # R 1, 1, 6/7, 5/7, 3/7 at 0.6 / 0.7 / 0.8 / 0.9 / 0.999999 -> 0. Groups: 3/7, 5/7, 6/7 -> P 1; R 1 -> 7/19.
    # AP = 3/7 + 2/7 + 1/7 + (1 + 7/19)/2 * 1/7 = 127/133 ~ 0.955. Both AUCs 1: every post-onset frame is above
    # every negative frame.
    drive = evaluate(*args, protocol="drive2021")
    check(drive, {"ap": Fr(127, 133), "auc_video": 1.0, "auc_frame": 1.0})
    # corrected (pre-accident): video scores 0.25, 0.25 | 0.35, 0.45 -> auc_video 0; sklearn AP = 2/4 at the only
    # threshold reaching a positive = 0.5. auc_frame: positive frames 0.15 x3 (0 + 2/2 each), 0.25 x2 (2 + 5/2
    # each) = 12 of 60 = 0.2.
    fixed = evaluate(*args, protocol="corrected", negatives="whole")
    check(fixed, {"ap": 0.5, "auc_video": 0.0, "auc_frame": 0.2})
    # The two numbers: AP 0.955 (drive2021) against 0.5 (corrected).
    assert drive["ap"] - fixed["ap"] > 0.45
    # The mTTA caveat: alarming at every step from threshold 0.15 gives recall 1 with leads 3 s and 2 s, so
    # mtta = 2.5 s and tta_r80 = 0.8 * 2.5 = 2 s even though precision there is only 2/4.
    check(fixed, {"mtta": 2.5, "tta_r80": 2.0, "p_at_r80": 0.5})


def test_corrected_accepts_toa_at_clip_end_but_drive2021_does_not():
    # toa = T: every step is pre-accident (corrected), but no post-onset frame for DRIVE's pred[toa:].
    s = np.array([[0.15, 0.65, 0.75], [0.25, 0.15, 0.35]])
    result = evaluate(s, [1, 0], [3, -1], 1.0)
    # v0 alarms at 0.65 at step 1: lead (3 - 1)/1 = 2 s at threshold 0.5.
    check(result, {"auc_video": 1.0, "tta05": 2.0, "p05": 1.0, "r05": 1.0})
    with pytest.raises(ValueError, match="post-onset"):
        evaluate(s, [1, 0], [3, -1], 1.0, protocol="drive2021")


def test_list_input_equals_array_input():
    for protocol in ALL:
        assert evaluate(list(A), A_LABELS, A_TOAS, A_FPS, protocol=protocol) == evaluate(
            A, A_LABELS, A_TOAS, A_FPS, protocol=protocol
        )


# ----------------------------------------------------------------------------------------------------------------
# Fixation distance
# ----------------------------------------------------------------------------------------------------------------
FIX_SCORES = np.array([[0.15, 0.65, 0.75], [0.25, 0.15, 0.35]])
GT = np.array([[[10, 20], [0, 5], [0, 0]], [[0, 0], [0, 0], [0, 0]]], dtype=float)
PRED = np.array([[[13, 24], [6, 13], [7, 7]], [[1, 1], [2, 2], [3, 4]]], dtype=float)


def test_fixation_distance():
    # v0: step 0 gt (10, 20), pred (13, 24): distance 5; step 1 gt (0, 5), pred (6, 13): distance 10; step 2 gt (0, 0).
    # v1: no valid ground truth.
    # drive2021 keeps gt x > 0 only: v0 -> step 0 -> 5; v1 skipped. Mean over 1 video: 5.
    # corrected keeps gt != (0, 0): v0 -> steps 0, 1 -> (5 + 10)/2 = 7.5; v1 skipped.
    args = (FIX_SCORES, [1, 0], [2, -1], 1.0)
    d = evaluate(*args, protocol="drive2021", fixations=PRED, gt_fixations=GT)
    c = evaluate(*args, protocol="corrected", fixations=PRED, gt_fixations=GT)
    assert d["fixation_distance"] == approx(5.0) and d["n_fixation_videos"] == 1
    assert c["fixation_distance"] == approx(7.5) and c["n_fixation_videos"] == 1
    # With a mask: v0 step 0 and v1 step 2 (gt (0, 0), pred (3, 4): distance 5).
    # corrected uses the mask alone: (5 + 5)/2 = 5 over 2 videos; drive2021 also needs x > 0: v0 only -> 5.
    mask = np.array([[True, False, False], [False, False, True]])
    c = evaluate(*args, protocol="corrected", fixations=PRED, gt_fixations=GT, gt_fixation_mask=mask)
    d = evaluate(*args, protocol="drive2021", fixations=PRED, gt_fixations=GT, gt_fixation_mask=mask)
    assert c["fixation_distance"] == approx(5.0) and c["n_fixation_videos"] == 2
    assert d["fixation_distance"] == approx(5.0) and d["n_fixation_videos"] == 1
    # No valid frame anywhere: the key is absent (the reference's NaN).
    none = evaluate(*args, protocol="drive2021", fixations=PRED, gt_fixations=np.zeros_like(GT))
    assert "fixation_distance" not in none and none["n_fixation_videos"] == 0
    # Protocols without a fixation metric ignore fixations; metrics not defined are absent.
    u = evaluate(*args, protocol="ustring2020", fixations=PRED, gt_fixations=GT)
    assert "fixation_distance" not in u and "auc_video" not in u


def test_fixation_input_errors():
    args = (FIX_SCORES, [1, 0], [2, -1], 1.0)
    with pytest.raises(ValueError, match="both fixations and gt_fixations"):
        evaluate(*args, fixations=PRED)
    with pytest.raises(ValueError, match="shape"):
        evaluate(*args, fixations=PRED[:, :2], gt_fixations=GT)
    with pytest.raises(ValueError, match="gt_fixation_mask"):
        evaluate(*args, fixations=PRED, gt_fixations=GT, gt_fixation_mask=np.ones((2, 2), bool))


# ----------------------------------------------------------------------------------------------------------------
# Bootstrap
# ----------------------------------------------------------------------------------------------------------------


def synthetic(n, seed, t=8):
    """n clips (every other one positive) whose scores rise, by a random amount, over the 3 steps before toa."""
    rng = np.random.default_rng(seed)
    labels = np.arange(n) % 2
    toas = np.where(labels == 1, rng.integers(3, t, n), -1)
    scores = np.clip(rng.normal(0.3, 0.15, (n, t)), 0, 1)
    for i in np.flatnonzero(labels):
        ramp = np.clip(np.arange(t) - toas[i] + 3, 0, None) / 3
        scores[i] = np.clip(scores[i] + 0.5 * ramp * rng.random(), 0, 1)
    return np.round(scores, 3), labels, toas


@pytest.mark.parametrize("protocol", ALL)
def test_bootstrap_interval_contains_point_and_is_json(protocol):
    scores, labels, toas = synthetic(40, 0)
    if protocol == "dsa2016":
        # Exact zeros leave dsa2016's skipped rows at 0: a recall-0 group with Time 0 that enters mTTA with weight
        # 1 / (number of unique recalls), which resamples (with repeated videos, fewer unique recalls) raise; the
        # point then lies above the interval. Off zero, mTTA is a smooth statistic again.
        scores = np.maximum(scores, 0.001)
    result = evaluate(scores, labels, toas, 4.0, protocol=protocol, bootstrap=80, seed=1)
    metrics = [k for k in result if f"{k}_ci_low" in result]
    assert metrics and all(k in result for k in ("ap", "mtta"))
    for k in metrics:
        assert result[f"{k}_ci_low"] <= result[k] <= result[f"{k}_ci_high"], k
    assert "n_videos_ci_low" not in result and result["bootstrap"] == 80 and result["bootstrap_skipped"] == 0
    text = json.dumps(result, allow_nan=False)
    assert json.loads(text) == result


def test_bootstrap_reproducible_by_seed():
    scores, labels, toas = synthetic(30, 1)
    a = evaluate(scores, labels, toas, 4.0, bootstrap=40, seed=7)
    b = evaluate(scores, labels, toas, 4.0, bootstrap=40, seed=7)
    c = evaluate(scores, labels, toas, 4.0, bootstrap=40, seed=8)
    assert a == b
    assert a["auc_video_ci_low"] != c["auc_video_ci_low"] or a["auc_video_ci_high"] != c["auc_video_ci_high"]
    # The point estimates do not depend on the bootstrap.
    plain = evaluate(scores, labels, toas, 4.0)
    assert all(a[k] == v for k, v in plain.items())


def test_bootstrap_narrows_with_more_videos():
    # 16 copies of the same 24 clips: identical point estimates, intervals about 4x narrower.
    scores, labels, toas = synthetic(24, 3)
    small = evaluate(scores, labels, toas, 4.0, bootstrap=60, seed=0, negatives="whole")
    big = evaluate(np.tile(scores, (16, 1)), np.tile(labels, 16), np.tile(toas, 16), 4.0, bootstrap=60, seed=0,
                   negatives="whole")
    for k in ("ap", "auc_video", "auc_frame", "mtta"):
        assert big[k] == approx(small[k])
        width_small = small[f"{k}_ci_high"] - small[f"{k}_ci_low"]
        width_big = big[f"{k}_ci_high"] - big[f"{k}_ci_low"]
        assert width_big < 0.5 * width_small, k


def test_bootstrap_skips_single_class_resamples():
    # 1 positive among 4: a resample misses it with probability (3/4)^4 ~ 0.32.
    result = evaluate(A[[0, 3, 4, 1]], [1, 0, 0, 0], [4, -1, -1, -1], 2.0, bootstrap=50, seed=0)
    assert 0 < result["bootstrap_skipped"] < 50 and result["bootstrap"] == 50
    assert result["auc_video_ci_low"] <= result["auc_video_ci_high"]
    json.dumps(result, allow_nan=False)


def test_every_protocol_json_serialisable_on_golden_dumps():
    for protocol in ALL:
        for args, kw in (
            ((A, A_LABELS, A_TOAS, A_FPS), {}),
            (C_ARGS, {}),
            ((B, B_LABELS, B_TOAS, B_FPS), {"total_seconds": 5.0} if protocol == "ustring2020" else {}),
        ):
            result = evaluate(*args, protocol=protocol, **kw)
            json.dumps(result, allow_nan=False)
            assert all(isinstance(v, (int, float, str)) and not isinstance(v, bool) for v in result.values())


# ----------------------------------------------------------------------------------------------------------------
# API and bad input
# ----------------------------------------------------------------------------------------------------------------


def test_protocols_registry_and_describe():
    assert set(PROTOCOLS) == set(ALL)
    for name, fn in PROTOCOLS.items():
        assert fn(A, A_LABELS, A_TOAS, A_FPS) == evaluate(A, A_LABELS, A_TOAS, A_FPS, protocol=name)
        text = describe(name)
        assert text.startswith(f'Protocol "{name}"') and len(text) > 400
    drive_text = describe("drive2021")
    for quirk in ("B8", "B22", "B23", "post-onset", "last frame"):
        assert quirk in drive_text
    assert "pre-accident" in describe("corrected") and "T / fps" in describe("ustring2020")
    with pytest.raises(ValueError, match="unknown protocol"):
        describe("nexar")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"labels": [1, 0, 1, 0]}, "4 values but scores has 5"),
        ({"toas": [4, 3, 2, -1]}, "4 values but scores has 5"),
        ({"fps": [2.0, 2.0]}, "2 values but scores has 5"),
        ({"labels": [1, 2, 1, 0, 0]}, "labels must be 0 or 1"),
        ({"toas": [-1, 3, 2, -1, -1]}, "positive but has no toa"),
        ({"toas": [7, 3, 2, -1, -1]}, "beyond the clip"),
        ({"toas": [4, 3, 2, 1, -1]}, "negative but has toa"),
        ({"toas": [2.0, 1.5, 1.0, -1, -1]}, "not seconds"),
        ({"scores": A * 1.5}, r"outside \[0, 1\]"),
        ({"scores": np.where(A > 0.9, np.nan, A)}, "NaN"),
        ({"scores": A - 0.1}, r"outside \[0, 1\]"),
        ({"labels": [1, 1, 1, 1, 1], "toas": [4, 3, 2, 1, 1]}, "both positive and negative"),
        ({"fps": 0.0}, "fps must be positive"),
        ({"protocol": "nexar"}, "unknown protocol"),
        ({"protocol": "corrected", "threshold_step": 0.1}, "takes no option threshold_step"),
        ({"protocol": "ustring2020", "threshold_step": 0.0}, "threshold_step"),
        ({"protocol": "dsa2016", "n_frames": 0}, "n_frames"),
        ({"protocol": "dsa2016", "argsort": "quicksort"}, "argsort must be one of 'introsort', 'numpy'"),
        ({"protocol": "ustring2020", "argsort": None}, "argsort must be one of"),
        ({"protocol": "drive2021", "argsort": "numpy"}, "takes no option argsort"),
        ({"bootstrap": -1}, "bootstrap"),
        ({"scores": [A[0], A[1], A[2], A[3], np.zeros((2, 3))]}, "must be 1-D"),
        ({"scores": [A[0], A[1], A[2], A[3], np.array([])]}, "no step"),
    ],
)
def test_bad_input_raises(kwargs, match):
    args = {"scores": A, "labels": A_LABELS, "toas": A_TOAS, "fps": A_FPS, **kwargs}
    with pytest.raises(ValueError, match=match):
        evaluate(**args)
