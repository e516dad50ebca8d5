"""boxes.source=simulated: the ground truth through a simulated detector, each error doing what its rate says,
seeded per clip, checked before compute and recorded in the feature folder's settings."""

from __future__ import annotations

import json
from dataclasses import asdict

import numpy as np
import pytest
import torch

from drive.data import DataConfig, open_dataset, open_split
from drive.precompute.detector import DetectorConfig, corrupt, streams
from drive.precompute.features import (
    BoxConfig,
    FeaturesConfig,
    select_boxes,
    settings,
    simulated_boxes,
    write_features,
)
from drive.pretraining.saliency import SaliencyModelConfig, build_model
from drive.runs.preflight import PreflightError
from drive.vision.attention import to_tensor
from drive.vision.objects import roi_align

from ..tolerance import assert_close_to_scale

SIZE = (60, 100)  # (H, W)
#: Three road users over four steps: a large car, a small pedestrian (hidden at step 2), a truck at the edge.
TRUTH = np.zeros((4, 3, 6), np.float32)
TRUTH[:, 0] = [10, 20, 50, 50, 1, 1]
TRUTH[:, 1] = [60, 30, 64, 35, 1, 3]
TRUTH[2, 1] = 0
TRUTH[:, 2] = [80, 0, 100, 25, 1, 2]


def boxes(max_objects=5, min_score=0.0, **rates) -> BoxConfig:
    return BoxConfig(source="simulated", max_objects=max_objects, min_score=min_score,
                     simulated=DetectorConfig(**rates))


def test_zero_rates_give_the_ground_truth_exactly():
    for truth, size in ((TRUTH, SIZE), (np.random.default_rng(1).random((6, 7, 6)).astype(np.float32) * 40, SIZE)):
        truth = truth.copy()
        truth[..., [2, 3]] += truth[..., [0, 1]]  # corners in order
        out = simulated_boxes(truth, boxes(seed=7, small_height=0.5, false_positive_score=0.3), size, "1/002")
        assert np.array_equal(out, select_boxes(truth, 5, 0.0, size))


def test_a_miss_rate_of_one_drops_every_object_and_a_small_miss_rate_only_the_small_ones():
    assert not simulated_boxes(TRUTH, boxes(miss_rate=1.0), SIZE, "a").any()
    out = simulated_boxes(TRUTH, boxes(small_miss_rate=1.0, small_height=0.1), SIZE, "a")  # below 6 px high
    kept = {tuple(row[:4]) for row in out.reshape(-1, 6) if row[4] > 0}
    assert kept == {(10, 20, 50, 50), (80, 0, 100, 25)}
    assert np.array_equal(out, select_boxes(np.delete(TRUTH, 1, axis=1), 5, 0.0, SIZE))


def test_swaps_at_rate_one_exchange_two_objects_from_the_second_step_on():
    truth = TRUTH[:, [0, 2]]  # two objects, so the pair is forced
    plain = select_boxes(truth, 3, 0.0, SIZE)
    out = simulated_boxes(truth, boxes(max_objects=3, swap_rate=1.0), SIZE, "a")
    assert np.array_equal(out[0], plain[0])  # nothing to switch from at the first step
    assert np.array_equal(out[1], plain[1][[1, 0, 2]])  # swapped at step 1 ...
    assert np.array_equal(out[2], plain[2])  # ... and back at step 2, each swap holding from its step on
    assert np.array_equal(out[3], plain[3][[1, 0, 2]])
    one = simulated_boxes(TRUTH[:, :1], boxes(swap_rate=1.0), SIZE, "a")  # a single object has nobody to swap with
    assert np.array_equal(one, select_boxes(TRUTH[:, :1], 5, 0.0, SIZE))


def test_jitter_keeps_every_box_inside_the_frame_with_a_positive_area():
    truth = np.repeat(TRUTH[:1], 500, axis=0)
    out = simulated_boxes(truth, boxes(jitter=2.0), SIZE, "a")
    shown = out[..., 4] > 0
    assert shown.sum(axis=1).tolist() == [3] * 500  # no box lost
    x1, y1, x2, y2 = (out[..., i][shown] for i in range(4))
    assert (x1 >= 0).all() and (y1 >= 0).all() and (x2 <= SIZE[1]).all() and (y2 <= SIZE[0]).all()
    assert ((x2 > x1) & (y2 > y1)).all()
    small = simulated_boxes(truth, boxes(jitter=0.05), SIZE, "a")
    assert 0 < np.abs(small[..., :4] - select_boxes(truth, 5, 0.0, SIZE)[..., :4]).max() < 10


def test_false_positives_come_at_the_configured_mean_scored_below_the_real_boxes():
    steps, mean = 4000, 1.5
    truth = np.repeat(TRUTH[:1], steps, axis=0)
    raw = corrupt(truth, DetectorConfig(false_positives=mean, false_positive_score=0.4, score_spread=0.3), SIZE,
                  streams(0, "a"))
    fake = (raw[..., 6] == 0) & (raw[..., 4] > 0)
    # Poisson: the mean of 4,000 counts has a standard deviation of sqrt(1.5 / 4000) = 0.019; 0.1 is over 5 of them.
    assert abs(fake.sum() / steps - mean) < 0.1
    rows, real = raw[fake], raw[raw[..., 6] > 0]
    assert (rows[:, 4] <= 0.4).all() and (real[:, 4] > 0.7).all() and (real[:, 4] <= 1).all()
    assert (rows[:, :2] >= 0).all() and (rows[:, 2] <= SIZE[1]).all() and (rows[:, 3] <= SIZE[0]).all()
    copied = {(round(float(r[2] - r[0]), 3), round(float(r[3] - r[1]), 3), float(r[5])) for r in rows}
    assert copied == {(40.0, 30.0, 1.0), (4.0, 5.0, 3.0), (20.0, 25.0, 2.0)}  # sizes and classes of real boxes
    out = simulated_boxes(truth, boxes(max_objects=19, min_score=0.4, false_positives=mean,
                                       false_positive_score=0.4, score_spread=0.3), SIZE, "a")
    plain = select_boxes(truth, 19, 0.0, SIZE)
    assert np.array_equal(out[..., [0, 1, 2, 3, 5]], plain[..., [0, 1, 2, 3, 5]])  # min_score drops every fake
    assert np.array_equal(out[..., 4] > 0, plain[..., 4] > 0)


def test_the_same_seed_and_clip_give_the_same_boxes_and_another_seed_or_clip_others():
    rates = dict(miss_rate=0.3, false_positives=1.0, jitter=0.1, score_spread=0.5, swap_rate=0.3)
    truth = np.repeat(TRUTH, 10, axis=0)
    first = simulated_boxes(truth, boxes(seed=3, **rates), SIZE, "1/002")
    assert np.array_equal(first, simulated_boxes(truth, boxes(seed=3, **rates), SIZE, "1/002"))
    assert not np.array_equal(first, simulated_boxes(truth, boxes(seed=4, **rates), SIZE, "1/002"))
    assert not np.array_equal(first, simulated_boxes(truth, boxes(seed=3, **rates), SIZE, "1/003"))
    # one stream per kind of error: switching false positives off leaves the misses where they were
    no_fakes = corrupt(truth, DetectorConfig(**{**rates, "false_positives": 0.0}), SIZE, streams(3, "1/002"))
    with_fakes = corrupt(truth, DetectorConfig(**rates), SIZE, streams(3, "1/002"))
    assert np.array_equal(no_fakes, with_fakes[:, :3])


def config(root, saliency, out, **rates) -> FeaturesConfig:
    cfg = FeaturesConfig(data=DataConfig(root=str(root), frame_interval=3, synthetic_preset=None),
                         saliency=SaliencyModelConfig(checkpoint=saliency), out=str(out),
                         boxes=boxes(max_objects=4, **rates), dtype="float32", batch_frames=4)
    cfg.data.train_split, cfg.data.val_split = "testing", None  # one split is enough
    return cfg


@pytest.mark.parametrize("key, value, message", [
    ("miss_rate", 1.5, "boxes.simulated.miss_rate=1.5 must be in [0, 1]"),
    ("swap_rate", -0.1, "boxes.simulated.swap_rate=-0.1 must be in [0, 1]"),
    ("false_positives", -1.0, "boxes.simulated.false_positives=-1.0 must be at least 0"),
    ("jitter", float("nan"), "boxes.simulated.jitter=nan must be a finite number"),
    ("seed", -2, "boxes.simulated.seed=-2 must be an integer"),
])
def test_bad_rates_are_refused_naming_the_key_before_compute(tmp_path, key, value, message):
    with pytest.raises(PreflightError, match=message.replace("[", r"\[").replace("]", r"\]")):
        write_features(config(tmp_path / "data", None, tmp_path / "out", **{key: value}))  # before the data is read
    assert not (tmp_path / "out").exists()


def test_detector_rates_with_another_source_are_refused_and_left_out_of_its_settings(tmp_path):
    cfg = config(tmp_path / "data", None, tmp_path / "out", miss_rate=0.2)
    cfg.boxes.source = "synthetic"
    with pytest.raises(PreflightError, match="boxes.simulated is set but boxes.source=synthetic"):
        write_features(cfg)
    cfg.boxes.simulated = DetectorConfig()
    assert "simulated" not in settings(cfg)["boxes"]  # folders written before the detector existed still match


def test_simulated_boxes_get_their_features_and_other_rates_are_refused(tiny_root, tiny_saliency, tmp_path):
    rates = dict(miss_rate=0.2, false_positives=1.0, jitter=0.08, score_spread=0.5, false_positive_score=0.6,
                 swap_rate=0.2, seed=1)
    cfg = config(tiny_root, tiny_saliency, tmp_path / "sim", **rates)
    write_features(cfg)
    saved = json.loads((tmp_path / "sim" / "features.json").read_text())["settings"]["boxes"]
    assert saved["source"] == "simulated" and saved["simulated"] == {**asdict(DetectorConfig()), **rates}
    videos, features = open_split(cfg.data, "testing", maps=False), open_dataset(tmp_path / "sim", "dad_features",
                                                                                  "testing")
    by_id = {features[i].video_id: features[i] for i in range(len(features))}
    assert len(by_id) == len(videos)
    fakes = 0
    for i in range(len(videos)):
        clip = videos[i]
        det = by_id[clip.video_id].detections
        assert np.array_equal(det, simulated_boxes(clip.meta["boxes"], cfg.boxes, clip.size, clip.video_id))
        assert not np.array_equal(det, select_boxes(clip.meta["boxes"], 4, 0.0, clip.size))
        fakes += int(((det[..., 4] > 0) & (det[..., 4] <= 0.5)).sum())
    assert fakes  # false positives made it into the files
    clip = next(videos[i] for i in range(len(videos)) if (by_id[videos[i].video_id].detections[..., 4] <= 0.5).any()
                and (by_id[videos[i].video_id].detections[..., 4] > 0).any())
    saved = by_id[clip.video_id]
    fake = (saved.detections[..., 4] > 0) & (saved.detections[..., 4] <= 0.5)
    t, slot = map(int, np.argwhere(fake)[0])
    model = build_model(SaliencyModelConfig(checkpoint=tiny_saliency)).eval()
    with torch.no_grad():
        fmap = model.multilevel_features(to_tensor(clip.frames[t:t + 1], "cpu"))
        expected = roi_align(fmap, torch.as_tensor(saved.detections[t:t + 1, :, :4]), clip.size)[0, slot]
    assert_close_to_scale(saved.features[t, 1 + slot], expected.numpy(), 1e-4, "false positive's feature")
    other = config(tiny_root, tiny_saliency, tmp_path / "sim", **{**rates, "miss_rate": 0.3})
    with pytest.raises(PreflightError, match=r"features made with other settings \(boxes differ\)"):
        write_features(other)


def test_the_learning_detector_preset_composes_with_valid_rates():
    from hydra import compose, initialize_config_dir

    from drive.cli._hydra import to_schema
    from drive.cli.features import CONFIGS
    from drive.precompute.detector import detector_problems

    with initialize_config_dir(config_dir=CONFIGS, version_base="1.3"):
        cfg = to_schema(FeaturesConfig, compose("features_learning_detector"))
        plain = to_schema(FeaturesConfig, compose("features_learning"))
    assert cfg.out == "data/features/learning_detector" and cfg.boxes.source == "simulated"
    assert cfg.data == plain.data and cfg.saliency == plain.saliency and cfg.boxes.max_objects == 19
    assert cfg.boxes.simulated.miss_rate > 0 and not detector_problems(cfg.boxes.simulated)
