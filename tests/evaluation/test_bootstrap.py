"""The bootstrap over seeds x test videos (drive.evaluation.sweeps): resampled metrics equal the protocols' on the
materialised resample, intervals respect the metric's range, the paired bootstrap decides "A beats B", and every
draw is seeded."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.metrics import average_precision_score, roc_auc_score

from drive.evaluation.protocols import evaluate
from drive.evaluation.report import load_dump
from drive.evaluation.sweeps import (
    RunTables,
    _draw_videos,
    configuration,
    hierarchical_bootstrap,
    interval,
    paired_bootstrap,
    rank_auc,
    resolution,
    run_seed,
    runs_by_configuration,
    seed_band,
)

from .builders import fake_run, fake_sweep, noisy_played


def random_dump(rng: np.random.Generator, n_pos: int, n_neg: int, grid: int) -> dict:
    """Clips of 2-7 steps, scores on a grid (ties), toas anywhere in [0, T], per-clip fps."""
    n = n_pos + n_neg
    lengths = rng.integers(2, 8, n)
    labels = np.r_[np.ones(n_pos, int), np.zeros(n_neg, int)]
    return {"scores": [np.round(rng.random(t) * grid) / grid for t in lengths], "labels": labels,
            "toas": np.array([rng.integers(0, t + 1) if y else -1 for t, y in zip(lengths, labels, strict=True)]),
            "fps": rng.choice([2.0, 3.0, 10.0], n), "video_ids": [f"c{i}" for i in range(n)]}


def tables_of(sweep, protocol="corrected") -> dict[str, list[RunTables]]:
    return {name: [RunTables.from_run(run, protocol) for run in runs]
            for name, runs in runs_by_configuration(sweep).items()}


def test_rank_auc_equals_sklearn_with_ties_and_weights():
    rng = np.random.default_rng(0)
    for grid in (3, 10, 1000):
        for _ in range(20):
            n = int(rng.integers(4, 40))
            labels = rng.integers(0, 2, n)
            labels[:2] = [0, 1]
            scores = np.round(rng.random(n) * grid) / grid
            assert rank_auc(scores, labels) == pytest.approx(roc_auc_score(labels, scores), abs=1e-12)
            counts = rng.integers(0, 4, (5, n))
            counts[:, :2] = 1  # both classes in every row
            got = rank_auc(scores, labels, counts)
            for row, c in zip(got, counts, strict=True):
                idx = np.repeat(np.arange(n), c)
                assert row == pytest.approx(roc_auc_score(labels[idx], scores[idx]), abs=1e-12)
                assert row == pytest.approx(roc_auc_score(labels, scores, sample_weight=c), abs=1e-12)


def test_resampled_metrics_equal_the_protocols_on_the_resample():
    rng = np.random.default_rng(1)
    for trial in range(12):
        dump = random_dump(rng, int(rng.integers(2, 7)), int(rng.integers(2, 7)), grid=int(rng.choice([5, 20, 1000])))
        if trial % 4 == 0:  # many zero scores: thresholds only above 0
            dump["scores"] = [s * (i % 2) for i, s in enumerate(dump["scores"])]
        fpr = float(rng.choice([0.1, 0.3]))
        corrected = RunTables(dump, "corrected", fpr=fpr, negatives="whole")
        short = [min(a, len(s) - 1) if a >= 0 else -1 for a, s in zip(dump["toas"], dump["scores"], strict=True)]
        drive = RunTables({**dump, "toas": np.array(short)}, "drive2021")
        counts = _draw_videos(rng, dump["labels"], (15,))
        for tables, options in ((corrected, {"fpr": fpr, "negatives": "whole"}), (drive, {})):
            got = tables.metrics(counts)
            full = tables.full()
            args = dump if tables is corrected else {**dump, "toas": np.array(short)}
            direct = evaluate(args["scores"], args["labels"], args["toas"], args["fps"], protocol=tables.protocol,
                              **options)
            for name in tables.names:
                assert full[name] == pytest.approx(direct[name], abs=1e-12), name
            for r, c in enumerate(counts):
                idx = np.repeat(np.arange(c.size), c)
                ref = evaluate([args["scores"][i] for i in idx], args["labels"][idx], args["toas"][idx],
                               args["fps"][idx], protocol=tables.protocol, **options)
                for name in tables.names:
                    assert got[name][r] == pytest.approx(ref[name], abs=1e-12), (tables.protocol, name)
        labels = dump["labels"]
        assert corrected.metrics(counts)["ap"][0] == pytest.approx(
            average_precision_score(labels, [float(s[:a].max()) if y and a else (0.0 if y else float(s.max()))
                                             for s, y, a in zip(dump["scores"], labels, dump["toas"], strict=True)],
                                    sample_weight=counts[0]), abs=1e-12)


def test_hierarchical_interval_stays_in_range_and_holds_the_point(tmp_path):
    sweep = fake_sweep(tmp_path / "sweep", seeds=4, shifts={"drive": 0.15, "ablation_sl": 0.0})
    for name, runs in tables_of(sweep).items():
        for videos in ("shared", "per_seed"):
            result = hierarchical_bootstrap(runs, resamples=400, seed=3, videos=videos)
            for metric in ("auc_video", "ap", "recall_fpr10"):
                r = result[metric]
                assert 0.0 <= r["ci_low"] <= r["point"] <= r["ci_high"] <= 1.0, (name, metric, r)
            for metric in ("tta_fpr10", "mtta", "tta_r80"):
                r = result[metric]
                assert 0.0 <= r["ci_low"] <= r["point"] <= r["ci_high"] <= 4.0, (name, metric, r)  # toa 8 / fps 2
            assert result["auc_video"]["n_seeds"] == 4
            expected = np.mean([evaluate(**{k: d[k] for k in ("scores", "labels", "toas", "fps")})["auc_video"]
                                for d in (load_dump(run / "test_scores.npz")
                                          for run in runs_by_configuration(sweep)[name])])
            assert result["auc_video"]["point"] == pytest.approx(expected, abs=1e-12)
    drive = tables_of(sweep)["experiment=drive,train.epochs=2"]
    shared = hierarchical_bootstrap(drive, 400, seed=3)["auc_video"]["half_width"]
    nested = hierarchical_bootstrap(drive, 400, seed=3, videos="per_seed")["auc_video"]["half_width"]
    assert nested < shared  # independent per-seed draws average the test set's error away over seeds


def test_paired_bootstrap_sees_a_clear_shift_and_no_difference_between_equals(tmp_path):
    # A's accident scores are B's plus 0.3 (same seeds, same noise, same test videos): A ahead in every resample.
    root = tmp_path / "pairs"
    for seed in range(3):
        for experiment, shift in (("a", 0.3), ("b", 0.0), ("c", 0.0)):
            played = noisy_played(60, 11 + seed if experiment != "c" else 50 + seed, shift=shift)
            fake_run(root / f"{experiment}{seed}", [f"seed={seed}", f"experiment={experiment}"], True, seed,
                     played=played)
    runs = tables_of(root)
    a, b, c = runs["experiment=a"], runs["experiment=b"], runs["experiment=c"]
    assert [r.seed for r in a] == [0, 1, 2] and run_seed(root / "a1") == 1
    ahead = paired_bootstrap(a, b, resamples=500, seed=0)
    for metric in ("auc_video", "tta_fpr10"):
        assert ahead[metric]["paired"] and ahead[metric]["p_a_better"] > 0.99
        assert 0 < ahead[metric]["ci_low"] <= ahead[metric]["diff"] <= ahead[metric]["ci_high"]
    behind = paired_bootstrap(b, a, resamples=500, seed=0)
    assert behind["auc_video"]["p_b_better"] > 0.99 and behind["auc_video"]["ci_high"] < 0
    same = paired_bootstrap(b, b, resamples=500, seed=0)  # identical: every resampled difference is 0
    for r in same.values():
        assert r["diff"] == 0.0 and r["ci_low"] == r["ci_high"] == 0.0 and r["p_a_better"] == 0.0
    alike = paired_bootstrap(b, c, resamples=500, seed=0)  # the same model up to its noise draw
    for metric in ("auc_video", "tta_fpr10", "ap"):
        assert alike[metric]["ci_low"] <= 0.0 <= alike[metric]["ci_high"], metric
    found = resolution({"a": a, "b": b, "c": c}, resamples=300, seed=0)
    assert found["auc_video"]["pairs"] == 3
    assert found["auc_video"]["min"] <= found["auc_video"]["median"] <= found["auc_video"]["max"] < 0.5


def test_seeds_pair_only_when_both_sides_ran_the_same(tmp_path):
    dump = noisy_played(20, 1)
    a = [RunTables(dump, seed=s) for s in (0, 1)]
    b = [RunTables(noisy_played(20, 2), seed=s) for s in (1, 0)]
    assert paired_bootstrap(a, b, 50)["auc_video"]["paired"]  # matched by seed, whatever the order
    assert not paired_bootstrap(a, b[:1], 50)["auc_video"]["paired"]
    assert not paired_bootstrap(a, [RunTables(dump), RunTables(dump)], 50)["auc_video"]["paired"]  # seeds unknown
    moved = {**dump, "video_ids": dump["video_ids"][::-1]}
    with pytest.raises(ValueError, match="same test videos"):
        paired_bootstrap(a, [RunTables(moved, seed=0)], 50)
    with pytest.raises(ValueError, match="same test videos"):
        hierarchical_bootstrap([a[0], RunTables(moved, seed=1)], 50)
    with pytest.raises(ValueError, match="videos must be"):
        hierarchical_bootstrap(a, 50, videos="nested")
    with pytest.raises(ValueError, match="resamples"):
        hierarchical_bootstrap(a, 0)


def test_every_draw_is_seeded(tmp_path):
    sweep = fake_sweep(tmp_path / "sweep", seeds=3, shifts={"drive": 0.2, "ablation_sl": 0.0}, n=30)
    runs = tables_of(sweep)
    drive, sl = runs["experiment=drive,train.epochs=2"], runs["experiment=ablation_sl,train.epochs=2"]
    for videos in ("shared", "per_seed"):
        first = hierarchical_bootstrap(drive, 200, seed=5, videos=videos)
        again = hierarchical_bootstrap([RunTables.from_run(r) for r in
                                        runs_by_configuration(sweep)["experiment=drive,train.epochs=2"]],
                                       200, seed=5, videos=videos)
        assert first == again
        assert hierarchical_bootstrap(drive, 200, seed=6, videos=videos) != first
        assert paired_bootstrap(drive, sl, 200, seed=5, videos=videos) == paired_bootstrap(drive, sl, 200, seed=5,
                                                                                            videos=videos)
    low, high = seed_band([[0.9, 1.0], [1.0, 1.0], [0.95, 0.99]], 300, seed=0)
    assert np.all(low >= 0.9 - 1e-12) and np.all(high <= 1.0 + 1e-12) and np.all(low <= high)
    same_low, same_high = seed_band([[0.9, 1.0], [1.0, 1.0], [0.95, 0.99]], 300, seed=0)
    assert np.array_equal(low, same_low) and np.array_equal(high, same_high)
    one_low, one_high = seed_band([[0.7, 0.8]], 50)
    assert np.array_equal(one_low, [0.7, 0.8]) and np.array_equal(one_high, [0.7, 0.8])


@pytest.mark.slow
def test_bootstrap_of_a_benchmark_sized_sweep_stays_in_range():
    # 6 configurations x 5 seeds x 300 test videos of 30 steps, B = 1000: every row's interval and the paired
    # intervals between every two rows.
    rng = np.random.default_rng(0)
    n, steps = 300, 30
    labels = np.r_[np.ones(150, int), np.zeros(150, int)]
    toas = np.where(labels == 1, rng.integers(15, steps + 1, n), -1)
    configs = {}
    for c in range(6):
        configs[c] = []
        for s in range(5):
            rise = np.linspace(0, 1, steps)[None, :] * (0.3 + 0.1 * c) * labels[:, None]
            scores = np.clip(0.7 * rise + 0.5 * rng.random((n, steps)), 0, 1)
            configs[c].append(RunTables({"scores": list(scores), "labels": labels, "toas": toas,
                                         "fps": np.full(n, 2.0)}, seed=s))
    rows = {c: hierarchical_bootstrap(runs, 1000) for c, runs in configs.items()}
    resolution(configs, 1000)
    assert all(0 <= r["auc_video"]["ci_low"] <= r["auc_video"]["ci_high"] <= 1 for r in rows.values())


def test_learning_curve_bands_stay_inside_the_auc_range(tmp_path, monkeypatch):
    import matplotlib.axes

    bands = []
    original = matplotlib.axes.Axes.fill_between

    def record(self, x, low, high, **kw):
        bands.append((self, np.asarray(low), np.asarray(high)))  # titles are set after the plotting
        return original(self, x, low, high, **kw)

    monkeypatch.setattr(matplotlib.axes.Axes, "fill_between", record)
    # Validation AUCs at the top of the range: a t-interval over 3 seeds would reach past 1 (0.99 ± 0.06 and more).
    runs = [{"history": [{"epoch": e, "val": {"auc_video": a, "tta_fpr10": 0.5 * e}} for e, a in enumerate(aucs, 1)]}
            for aucs in ((0.95, 1.0), (1.0, 1.0), (0.99, 0.97))]
    from types import SimpleNamespace

    from drive.reporting.report import learning_curves

    rows = {"experiment=drive": SimpleNamespace(runs=[SimpleNamespace(results=r) for r in runs])}
    assert learning_curves(SimpleNamespace(rows=rows, resamples=200, seed=0), {}, tmp_path / "curves.png")
    (auc_axes, low, high), (lead_axes, _, _) = bands
    assert "AUC" in auc_axes.get_title() and "TTA@FPR10" in lead_axes.get_title()
    values = np.array([[h["val"]["auc_video"] for h in r["history"]] for r in runs])
    assert np.all(low >= values.min(axis=0) - 1e-12) and np.all(high <= values.max(axis=0) + 1e-12)  # in [0, 1]
    assert np.all(low <= high) and np.all(high <= 1.0)


def test_interval_is_students_t_over_seeds():
    stats = interval([1.0, 2.0, 3.0])
    assert stats["mean"] == 2.0 and stats["std"] == pytest.approx(1.0)
    assert stats["half_width"] == pytest.approx(4.302653 / np.sqrt(3), rel=1e-6)  # t(0.975, 2) = 4.3027
    single = interval([0.7])
    assert single["n"] == 1 and np.isnan(single["half_width"])
    with pytest.raises(ValueError):
        interval([])


def test_runs_are_grouped_by_overrides_without_the_seed(tmp_path):
    sweep = fake_sweep(tmp_path / "sweep")
    groups = runs_by_configuration(sweep)
    assert sorted(groups) == ["experiment=ablation_sl,train.epochs=2", "experiment=drive,train.epochs=2"]
    assert all(len(runs) == 3 for runs in groups.values())
    assert configuration(sweep / "0") == "experiment=drive,train.epochs=2"


def test_gap_share_puts_the_floor_at_0_the_ceiling_at_1_and_a_blend_between():
    from drive.evaluation.sweeps import gap_share

    rng = np.random.default_rng(3)
    floors, ceilings, blends = [], [], []
    for seed in (0, 1):
        base = random_dump(rng, 30, 30, 1000)
        labels = base["labels"]
        ceiling = dict(base, scores=[s * 0.3 + 0.7 * y for s, y in zip(base["scores"], labels, strict=True)])
        floors.append(RunTables(base, seed=seed))
        ceilings.append(RunTables(ceiling, seed=seed))
        blends.append(RunTables(dict(base, scores=[s * 0.6 + 0.1 * y for s, y in
                                                   zip(base["scores"], labels, strict=True)]), seed=seed))
    at_floor = gap_share(floors, floors, ceilings, resamples=200)["auc_video"]
    at_ceiling = gap_share(ceilings, floors, ceilings, resamples=200)["auc_video"]
    assert at_floor["point"] == 0 and at_floor["ci_low"] == at_floor["ci_high"] == 0  # every resample: 0
    assert at_ceiling["point"] == pytest.approx(1) and at_ceiling["ci_low"] == pytest.approx(1)
    gap = np.mean([c.full()["auc_video"] - f.full()["auc_video"] for c, f in zip(ceilings, floors, strict=True)])
    assert gap > 0.2  # the ceiling's labels-in-the-score is far ahead of the floor
    assert at_floor["margin"] == pytest.approx(-0.5 * gap) and at_floor["p_margin"] == 0
    assert at_ceiling["margin"] == pytest.approx(0.5 * gap) and at_ceiling["p_margin"] == 1
    blend = gap_share(blends, floors, ceilings, resamples=200)["auc_video"]
    x = np.mean([b.full()["auc_video"] for b in blends])
    f = np.mean([t.full()["auc_video"] for t in floors])
    assert blend["point"] == pytest.approx((x - f) / gap)  # worked from the three rows' full-split means
    assert 0 < blend["point"] < 1 and blend["ci_low"] <= blend["point"] <= blend["ci_high"]
    with pytest.raises(ValueError, match="same seeds"):
        gap_share(blends[:1], floors, ceilings)
