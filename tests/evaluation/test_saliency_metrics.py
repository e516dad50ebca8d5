"""Tests of drive.evaluation.saliency against values worked out by hand on tiny maps."""

import json
import math

import numpy as np
import pytest

from drive.evaluation.saliency import (
    MATLAB_EPS,
    auc_judd,
    cc,
    fixation_map_from_points,
    kld,
    nss,
    saliency_scores,
    sim,
)

A = np.array([[1.0, 2.0], [3.0, 4.0]])
B = np.array([[0.0, 1.0], [2.0, 3.0]])
HALF = np.array([[0.0, 0.0], [1.0, 1.0]])
FIX_BR = np.array([[False, False], [False, True]])  # bottom-right pixel fixated


# ---------------------------------------------------------------------------------------------------------- SIM


def test_sim_identical_is_one_and_disjoint_is_zero():
    assert sim(A, A) == pytest.approx(1.0, abs=1e-12)
    assert sim(np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[0.0, 0.0], [0.0, 1.0]])) == 0.0


def test_sim_worked_value():
    # B min-max -> [0, 1/3, 2/3, 1], sum 2 -> [0, 1/6, 1/3, 1/2]
    # HALF min-max -> [0, 0, 1, 1], sum 2 -> [0, 0, 1/2, 1/2]
    # sum of minima = 0 + 0 + 1/3 + 1/2 = 5/6
    assert sim(B, HALF) == pytest.approx(5 / 6, abs=1e-12)


def test_sim_min_max_normalises_unlike_pysaliency():
    # A = B + 1 has the same min-max normalisation, so SIM is again 5/6. pysaliency's SIM only divides by the sum:
    # A / 10 = [.1, .2, .3, .4] against [0, 0, .5, .5] would give .3 + .4 = .7.
    assert sim(A, HALF) == pytest.approx(5 / 6, abs=1e-12)
    assert sim(A, HALF) != pytest.approx(0.7)


def test_sim_degenerate_maps():
    assert sim(np.zeros((2, 2)), HALF) == 0.0  # zero prediction stays zero (MIT)
    assert math.isnan(sim(np.full((2, 2), 3.0), HALF))  # constant non-zero prediction: min-max is 0/0
    assert math.isnan(sim(A, np.full((2, 2), 3.0)))


# ----------------------------------------------------------------------------------------------------------- CC


def test_cc_self_negative_and_worked_value():
    assert cc(A, A) == pytest.approx(1.0, abs=1e-12)
    assert cc(-A, A) == pytest.approx(-1.0, abs=1e-12)
    # pred = [1, 2, 3, 4], gt = [1, 3, 2, 4]; both means 2.5
    # a = [-1.5, -.5, .5, 1.5], b = [-1.5, .5, -.5, 1.5]
    # sum(ab) = 2.25 - .25 - .25 + 2.25 = 4; sum(a^2) = sum(b^2) = 5; CC = 4 / 5 = 0.8
    assert cc(A, np.array([[1.0, 3.0], [2.0, 4.0]])) == pytest.approx(0.8, abs=1e-12)
    # B vs HALF: a = [-1.5, -.5, .5, 1.5], b = [-.5, -.5, .5, .5]; sum(ab) = 2, sum(a^2) = 5, sum(b^2) = 1
    assert cc(B, HALF) == pytest.approx(2 / math.sqrt(5), abs=1e-12)


def test_cc_constant_map_is_nan():
    assert math.isnan(cc(np.full((2, 2), 0.5), A))
    assert math.isnan(cc(A, np.full((2, 2), 0.5)))


# ---------------------------------------------------------------------------------------------------------- KLD


def test_kld_identical_is_zero():
    assert kld(A, A) == pytest.approx(0.0, abs=1e-12)
    assert kld(HALF, HALF) == pytest.approx(0.0, abs=1e-12)


def test_kld_worked_two_pixel_value_and_asymmetry():
    pred = np.array([[1.0, 3.0]])
    gt = np.array([[1.0, 1.0]])
    # P = [1/4, 3/4], Q = [1/2, 1/2]
    # KL = .5 ln(.5/.25) + .5 ln(.5/.75) = .5 ln(4/3) = 0.1438410362
    assert kld(pred, gt) == pytest.approx(0.5 * math.log(4 / 3), abs=1e-12)
    # swapped: P = [1/2, 1/2], Q = [1/4, 3/4]: .25 ln(.5) + .75 ln(1.5) = 0.1308120295
    assert kld(gt, pred) == pytest.approx(0.25 * math.log(0.5) + 0.75 * math.log(1.5), abs=1e-12)
    assert abs(kld(pred, gt) - kld(gt, pred)) > 0.01


def test_kld_worked_value_b_half():
    # P = [0, 1/6, 1/3, 1/2], Q = [0, 0, 1/2, 1/2]: .5 ln(.5 / (1/3)) + .5 ln(1) = .5 ln 1.5
    assert kld(B, HALF) == pytest.approx(0.5 * math.log(1.5), abs=1e-12)


def test_kld_minimum_value_reproduces_drive_and_differs_from_benchmark():
    pred = np.array([[1.0, 0.0]])
    gt = np.array([[1.0, 1.0]])
    # benchmark: P = [1, 0], Q = [.5, .5]
    # KL = .5 ln(eps + .5/(1 + eps)) + .5 ln(eps + .5/eps) ~= .5 ln(.5) + .5 ln(.5/eps) = .5 ln(.25/eps)
    # and eps = 2^-52, so .5 ln(2^50) = 25 ln 2 = 17.3286795
    assert kld(pred, gt) == pytest.approx(25 * math.log(2), abs=1e-9)
    # DRIVE (minimum_value=1e-6): P = [(1 + m), m] / (1 + 2m), Q = [.5, .5]
    # KL = .5 ln(.5 (1 + 2m) / (1 + m)) + .5 ln(.5 (1 + 2m) / m) ~= 6.2146
    m = 1e-6
    expected = 0.5 * math.log(0.5 * (1 + 2 * m) / (1 + m)) + 0.5 * math.log(0.5 * (1 + 2 * m) / m)
    got = kld(pred, gt, minimum_value=m)
    assert got == pytest.approx(expected, rel=1e-9)
    assert got < kld(pred, gt) - 10


def test_kld_zero_prediction_is_large_and_finite():
    # P stays 0 (MIT): KL = sum Q ln(eps + Q/eps); Q = [0, 0, .5, .5] -> ln(.5/eps) = 51 ln 2
    assert kld(np.zeros((2, 2)), HALF) == pytest.approx(51 * math.log(2), abs=1e-9)


def test_kld_rejects_negative_values_and_bad_minimum_value():
    with pytest.raises(ValueError, match="kld.*negative"):
        kld(A - 2.0, A)
    with pytest.raises(ValueError, match="kld.*negative"):
        kld(A, A - 2.0)
    with pytest.raises(ValueError, match="minimum_value"):
        kld(A, A, minimum_value=-1e-6)


def test_matlab_eps():
    assert MATLAB_EPS == np.finfo(np.float64).eps == 2.0**-52


# ---------------------------------------------------------------------------------------------------------- NSS


def test_nss_worked_value_uses_sample_std():
    fix = np.array([[0, 0], [1, 1]])  # fixations at the values 3 and 4
    # mean(A) = 2.5; sample variance = (2.25 + .25 + .25 + 2.25) / 3 = 5/3
    # z at 3 and 4 = .5 / sqrt(5/3) and 1.5 / sqrt(5/3); mean = 1 / sqrt(5/3) = sqrt(.6) = 0.7745966692
    assert nss(A, fix) == pytest.approx(math.sqrt(0.6), abs=1e-12)
    # the population std (pysaliency) would give 1 / sqrt(1.25) = 0.894
    assert nss(A, fix) != pytest.approx(1 / math.sqrt(1.25), abs=1e-3)
    # single fixation at 4: 1.5 / sqrt(5/3) = 1.1618950039
    assert nss(A, FIX_BR) == pytest.approx(1.5 / math.sqrt(5 / 3), abs=1e-12)


def test_nss_constant_map_is_nan():
    assert math.isnan(nss(np.ones((2, 2)), FIX_BR))


# ----------------------------------------------------------------------------------------------------- AUC-Judd


def test_auc_judd_unique_maximum_is_one():
    pred = np.array([[0.0, 0.0], [0.0, 1.0]])
    # one fixation at the maximum: points (0, 0), (0, 1), (1, 1) -> area 1
    assert auc_judd(pred, FIX_BR) == pytest.approx(1.0, abs=1e-12)
    assert auc_judd(pred, FIX_BR, jitter=False) == 1.0


def test_auc_judd_worked_two_fixation_value():
    fix = np.array([[False, True], [False, True]])  # fixations at the values 2 and 4
    # S = [0, 1/3, 2/3, 1]; thresholds (fixated values, descending) = [1, 1/3]; N_fix = 2, N_pix = 4
    # i=1: t=1,   #>=t = 1, TPR = 1/2, FPR = (1-1)/2 = 0
    # i=2: t=1/3, #>=t = 3, TPR = 1,   FPR = (3-2)/2 = 1/2
    # FPR = [0, 0, .5, 1], TPR = [0, .5, 1, 1]
    # area = 0 + .5 (.5 + 1)/2 + .5 (1 + 1)/2 = .375 + .5 = .875
    assert auc_judd(A, fix, jitter=False) == pytest.approx(0.875, abs=1e-12)
    assert auc_judd(A, fix) == pytest.approx(0.875, abs=1e-12)  # the jitter does not reorder well-separated values


def test_auc_judd_ties_counted_as_in_matlab():
    pred = np.array([[1.0, 1.0], [0.0, 0.0]])
    fix = np.array([[True, False], [False, False]])
    # S = [1, 1, 0, 0]; one threshold 1: #>=1 = 2, TPR = 1, FPR = (2-1)/3 = 1/3
    # area = (1/3)(0 + 1)/2 + (2/3)(1 + 1)/2 = 1/6 + 2/3 = 5/6
    assert auc_judd(pred, fix, jitter=False) == pytest.approx(5 / 6, abs=1e-12)


def test_auc_judd_random_map_is_about_half():
    rng = np.random.default_rng(1)
    pred = rng.random((100, 100))
    fix = np.zeros(pred.size, dtype=bool)
    fix[rng.choice(pred.size, size=1000, replace=False)] = True
    assert auc_judd(pred, fix.reshape(pred.shape)) == pytest.approx(0.5, abs=0.03)


def test_auc_judd_against_exact_roc_auc_without_ties():
    # The exact ROC AUC (what sklearn.metrics.roc_auc_score returns) of a map without ties is the fraction of
    # (fixated, non-fixated) pixel pairs that the map orders correctly; computed here by brute force.
    rng = np.random.default_rng(2)
    pred = rng.random((30, 30))
    fix = np.zeros(pred.size, dtype=bool)
    fix[rng.choice(pred.size, size=200, replace=False)] = True
    fix = fix.reshape(pred.shape)
    exact = float(np.mean(pred[fix][:, None] > pred[~fix][None, :]))
    got = auc_judd(pred, fix, jitter=False)
    # The MIT curve joins consecutive fixations by chords; with no ties that adds FPR_last / (2 N_fix).
    n_fix = int(fix.sum())
    fpr_last = ((pred >= pred[fix].min()).sum() - n_fix) / (pred.size - n_fix)
    assert got == pytest.approx(exact + fpr_last / (2 * n_fix), abs=1e-12)
    assert abs(got - exact) <= 1 / (2 * n_fix) + 1e-12


def test_auc_judd_constant_map():
    fix = FIX_BR
    assert math.isnan(auc_judd(np.ones((2, 2)), fix, jitter=False))
    v = auc_judd(np.ones((2, 2)), fix)  # with jitter the noise alone sets the value
    assert 0.0 <= v <= 1.0


def test_auc_judd_jitter_is_reproducible():
    pred = np.zeros((4, 4))
    pred[0, 0] = 1.0
    fix = np.eye(4, dtype=bool)
    assert auc_judd(pred, fix) == auc_judd(pred, fix) == auc_judd(pred, fix, rng=0)
    assert auc_judd(pred, fix, rng=np.random.default_rng(5)) == auc_judd(pred, fix, rng=5)


def test_auc_judd_all_pixels_fixated_raises():
    with pytest.raises(ValueError, match="auc_judd.*every pixel"):
        auc_judd(A, np.ones((2, 2), dtype=bool))


# ------------------------------------------------------------------------------------------------- invariances


def test_positive_scaling_invariance():
    rng = np.random.default_rng(3)
    pred = rng.random((5, 5))
    gt = rng.random((5, 5))
    fix = rng.random((5, 5)) > 0.6
    c = 7.5
    assert sim(c * pred, gt) == pytest.approx(sim(pred, gt), abs=1e-12)
    assert cc(c * pred, gt) == pytest.approx(cc(pred, gt), abs=1e-12)
    assert nss(c * pred, fix) == pytest.approx(nss(pred, fix), abs=1e-12)
    assert kld(c * pred, gt) == pytest.approx(kld(pred, gt), abs=1e-12)
    assert auc_judd(c * pred, fix, jitter=False) == auc_judd(pred, fix, jitter=False)
    assert auc_judd(c * pred, fix) == auc_judd(pred, fix)


# --------------------------------------------------------------------------------------------- input validation


@pytest.mark.parametrize("metric", [sim, cc, kld])
def test_all_zero_gt_raises_naming_metric(metric):
    with pytest.raises(ValueError, match=rf"{metric.__name__}: .*all zero"):
        metric(A, np.zeros((2, 2)))


@pytest.mark.parametrize("metric", [nss, auc_judd])
def test_empty_fixation_map_raises(metric):
    with pytest.raises(ValueError, match=rf"{metric.__name__}: .*no fixated pixel"):
        metric(A, np.zeros((2, 2), dtype=bool))


@pytest.mark.parametrize("metric", [sim, cc, kld, nss, auc_judd])
def test_mismatched_shapes_name_both(metric):
    with pytest.raises(ValueError, match=r"\(2, 2\).*\(2, 3\)"):
        metric(A, np.ones((2, 3)))


@pytest.mark.parametrize("metric", [sim, cc, kld, nss, auc_judd])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_nan_or_inf_prediction_raises(metric, bad):
    pred = A.copy()
    pred[0, 0] = bad
    with pytest.raises(ValueError, match="NaN or infinite"):
        metric(pred, FIX_BR)


@pytest.mark.parametrize("metric", [sim, cc, kld])
def test_nan_gt_raises(metric):
    gt = A.copy()
    gt[1, 1] = np.nan
    with pytest.raises(ValueError, match="NaN or infinite"):
        metric(A, gt)


@pytest.mark.parametrize("metric", [nss, auc_judd])
def test_fixation_map_must_be_binary(metric):
    with pytest.raises(ValueError, match="binary"):
        metric(A, np.array([[0.0, 0.5], [0.0, 1.0]]))
    with pytest.raises(ValueError, match="binary"):
        metric(A, np.array([[0, 2], [0, 0]]))
    with pytest.raises(ValueError, match="binary"):
        metric(A, np.array([[0.0, np.nan], [0.0, 1.0]]))
    # bool, int 0/1 and float 0./1. all mean the same fixations
    ref = metric(A, FIX_BR)
    assert metric(A, FIX_BR.astype(int)) == ref
    assert metric(A, FIX_BR.astype(float)) == ref


@pytest.mark.parametrize("metric", [sim, cc, kld, nss, auc_judd])
def test_non_2d_maps_raise(metric):
    with pytest.raises(ValueError, match=r"2-D"):
        metric(np.ones((2, 2, 1)), np.ones((2, 2, 1)))


# ------------------------------------------------------------------------------------------------ fixation maps


def test_fixation_map_from_points_rounds_and_clips():
    points = np.array([[0.4, 0.6], [2.5, 1.49], [10.0, -3.0], [np.nan, np.nan]])
    mask = np.array([True, True, True, False])
    out = fixation_map_from_points(points, mask, (3, 4))
    expected = np.zeros((3, 4), dtype=bool)
    expected[1, 0] = True  # (x .4 -> 0, y .6 -> 1)
    expected[1, 3] = True  # (x 2.5 -> 3, y 1.49 -> 1)
    expected[0, 3] = True  # (x 10 -> clipped to 3, y -3 -> clipped to 0)
    assert out.dtype == np.bool_
    np.testing.assert_array_equal(out, expected)


def test_fixation_map_from_points_edge_cases():
    assert not fixation_map_from_points(np.zeros((0, 2)), None, (2, 2)).any()
    assert not fixation_map_from_points([[1.0, 1.0]], np.array([False]), (2, 2)).any()
    np.testing.assert_array_equal(fixation_map_from_points([[1.0, 1.0]], None, (2, 2)), FIX_BR)
    with pytest.raises(ValueError, match="NaN"):
        fixation_map_from_points([[np.nan, 1.0]], None, (2, 2))
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        fixation_map_from_points(np.zeros((3, 3)), None, (2, 2))
    with pytest.raises(ValueError, match="mask"):
        fixation_map_from_points(np.zeros((3, 2)), np.array([1, 0, 1]), (2, 2))
    with pytest.raises(ValueError, match="shape"):
        fixation_map_from_points(np.zeros((1, 2)), None, (0, 2))


# ---------------------------------------------------------------------------------------------- saliency_scores


def _stack():
    preds = np.stack([A, B, A, B])
    gts = np.stack([A, HALF, np.zeros((2, 2)), HALF])  # frame 2 has an empty ground truth
    fix = np.stack([FIX_BR, np.zeros((2, 2), dtype=bool), FIX_BR, FIX_BR])  # frame 1 has no fixations
    vids = ["a", "a", "a", "b"]
    return preds, gts, fix, vids


def test_saliency_scores_means_and_video_means():
    preds, gts, fix, vids = _stack()
    out = saliency_scores(preds, gts, fix, vids)
    # used frames: 0 (A vs A), 1 (B vs HALF), 3 (B vs HALF); frame 2 skipped
    # SIM: 1, 5/6, 5/6 -> 8/9; per video: a (1 + 5/6)/2 = 11/12, b 5/6 -> 7/8
    assert out["sim"] == pytest.approx(8 / 9, abs=1e-12)
    assert out["sim_video_mean"] == pytest.approx(7 / 8, abs=1e-12)
    r = 2 / math.sqrt(5)  # CC of B vs HALF
    assert out["cc"] == pytest.approx((1 + 2 * r) / 3, abs=1e-12)
    assert out["cc_video_mean"] == pytest.approx(((1 + r) / 2 + r) / 2, abs=1e-12)
    k = 0.5 * math.log(1.5)  # KLD of B vs HALF
    assert out["kld"] == pytest.approx(2 * k / 3, abs=1e-12)
    assert out["kld_video_mean"] == pytest.approx((k / 2 + k) / 2, abs=1e-12)
    # NSS/AUC only on frames 0 and 3; both have the fixation at the maximum, z = 1.5 / sqrt(5/3)
    z = 1.5 / math.sqrt(5 / 3)
    assert out["nss"] == pytest.approx(z, abs=1e-12)
    assert out["nss_video_mean"] == pytest.approx(z, abs=1e-12)
    assert out["auc_judd"] == pytest.approx(1.0, abs=1e-12)
    assert out["n_frames"] == 4
    assert out["skipped_empty_gt"] == 1
    assert out["n_videos"] == 2
    assert [out[f"n_frames_{m}"] for m in ("sim", "cc", "kld", "nss", "auc_judd")] == [3, 3, 3, 2, 2]
    assert out["n_videos_nss"] == 2
    assert all(out[f"n_nan_{m}"] == 0 for m in ("sim", "cc", "kld", "nss", "auc_judd"))
    json.dumps(out, allow_nan=False)
    assert all(isinstance(v, (int, float)) and not isinstance(v, np.generic) for v in out.values())


def test_saliency_scores_without_fixations_or_videos():
    preds, gts, _, _ = _stack()
    out = saliency_scores(preds, gts)
    assert out["nss"] is None and out["auc_judd"] is None
    assert out["n_frames_nss"] == 0 and out["n_frames_auc_judd"] == 0
    assert "sim_video_mean" not in out and "n_videos" not in out
    assert out["sim"] == pytest.approx(8 / 9, abs=1e-12)
    json.dumps(out, allow_nan=False)


def test_saliency_scores_counts_nan_frames_and_leaves_them_out():
    preds = np.stack([B, np.ones((2, 2))])  # frame 1: constant prediction
    gts = np.stack([HALF, HALF])
    out = saliency_scores(preds, gts, video_ids=np.array([0, 1]))
    # frame 1: SIM and CC are NaN; KLD = .5 ln(.5/.25) * 2 = ln 2
    assert out["n_nan_sim"] == 1 and out["n_frames_sim"] == 1
    assert out["sim"] == pytest.approx(5 / 6, abs=1e-12)
    assert out["n_videos_sim"] == 1 and out["sim_video_mean"] == pytest.approx(5 / 6, abs=1e-12)
    assert out["n_frames_kld"] == 2
    assert out["kld"] == pytest.approx((0.5 * math.log(1.5) + math.log(2)) / 2, abs=1e-12)
    json.dumps(out, allow_nan=False)


def test_saliency_scores_kld_minimum_value_is_forwarded():
    preds = np.stack([np.array([[1.0, 0.0]])])
    gts = np.stack([np.array([[1.0, 1.0]])])
    out = saliency_scores(preds, gts, kld_minimum_value=1e-6)
    assert out["kld"] == pytest.approx(kld(preds[0], gts[0], minimum_value=1e-6), abs=1e-12)


def test_saliency_scores_validation():
    preds, gts, fix, vids = _stack()
    with pytest.raises(ValueError, match=r"\(4, 2, 2\).*\(4, 2, 3\)"):
        saliency_scores(preds, np.ones((4, 2, 3)))
    with pytest.raises(ValueError, match="T, H, W"):
        saliency_scores(preds[0], gts[0])
    with pytest.raises(ValueError, match="fixation_maps"):
        saliency_scores(preds, gts, fix[:3])
    with pytest.raises(ValueError, match="video_ids"):
        saliency_scores(preds, gts, fix, vids[:3])
    bad = preds.copy()
    bad[1, 0, 0] = np.nan
    with pytest.raises(ValueError, match="frame 1: .*NaN"):
        saliency_scores(bad, gts)
    bad_fix = fix.astype(float)
    bad_fix[3, 0, 0] = 0.5
    with pytest.raises(ValueError, match="frame 3: .*binary"):
        saliency_scores(preds, gts, bad_fix)
