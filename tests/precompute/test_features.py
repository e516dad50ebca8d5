"""drive-features: the DAD-layout feature files of a video dataset, their values, resume and refusals."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir

from drive.cli._hydra import to_schema
from drive.cli.features import CONFIGS  # registers the schema
from drive.data import DataConfig, open_dataset, open_split
from drive.precompute.features import (
    BoxConfig,
    FeaturesConfig,
    clip_stem,
    file_digest,
    select_boxes,
    write_features,
)
from drive.pretraining.saliency import SaliencyModelConfig, build_model
from drive.runs.preflight import PreflightError
from drive.vision.attention import to_tensor
from drive.vision.objects import roi_align

from ..tolerance import assert_close_to_scale


def config(root, saliency, out, **boxes) -> FeaturesConfig:
    return FeaturesConfig(data=DataConfig(root=str(root), frame_interval=3, synthetic_preset=None),
                          saliency=SaliencyModelConfig(checkpoint=saliency), out=str(out),
                          boxes=BoxConfig(max_objects=4, **boxes), dtype="float32", batch_frames=4)


@pytest.fixture(scope="module")
def written(tiny_root, tiny_saliency, tmp_path_factory):
    out = tmp_path_factory.mktemp("features") / "tiny"
    summary = write_features(config(tiny_root, tiny_saliency, out))
    return out, summary


def test_every_clip_gets_its_features_boxes_and_labels(written, tiny_root, tiny_saliency):
    out, summary = written
    model = build_model(SaliencyModelConfig(checkpoint=tiny_saliency)).eval()
    width = model.tap_channels
    assert summary["dim"] == width
    cfg = config(tiny_root, tiny_saliency, out).data
    for split in ("training", "validation", "testing"):
        videos, features = open_split(cfg, split, maps=False), open_dataset(out, "dad_features", split)
        assert len(features) == len(videos) == summary["splits"][split]["clips"]
        by_id = {features[i].video_id: features[i] for i in range(len(features))}
        for i in range(len(videos)):
            clip = videos[i]
            saved = by_id[clip.video_id]
            assert saved.features.shape == (clip.num_frames, 5, width)
            assert saved.label == clip.label and saved.toa == clip.toa and saved.fps == pytest.approx(clip.fps)
            assert saved.meta["frame_size"] == clip.size
            assert np.array_equal(saved.detections, select_boxes(clip.meta["boxes"], 4, 0.0, clip.size))
            empty = saved.detections[..., 4] == 0
            assert np.all(saved.features[:, 1:][empty] == 0)
    clip = open_split(cfg, "testing", maps=False)[0]
    saved = open_dataset(out, "dad_features", "testing")
    saved = next(saved[i] for i in range(len(saved)) if saved[i].video_id == clip.video_id)
    t, slot = map(int, np.argwhere(saved.detections[..., 4] > 0)[0])
    with torch.no_grad():
        fmap = model.multilevel_features(to_tensor(clip.frames[t:t + 1], "cpu"))
        expected = roi_align(fmap, torch.as_tensor(saved.detections[t:t + 1, :, :4]), clip.size)[0, slot]
        frame = fmap.mean(dim=(2, 3))[0]
    assert_close_to_scale(saved.features[t, 1 + slot], expected.numpy(), 1e-4, "box feature")
    assert_close_to_scale(saved.features[t, 0], frame.numpy(), 1e-4, "frame feature")


def test_select_boxes_keeps_the_largest_real_ones_clipped_to_the_frame():
    boxes = np.array([[[0, 0, 10, 10, 1, 1], [5, 5, 8, 8, 1, 3], [-5, 0, 50, 30, 1, 2], [0, 0, 30, 30, 0, 1]]],
                     np.float32)
    out = select_boxes(boxes, 2, 0.0, (20, 40))
    assert out.shape == (1, 2, 6)
    assert out[0, 0].tolist() == [0, 0, 40, 20, 1, 2]  # clipped to 40 x 20 and the largest
    assert out[0, 1].tolist() == [0, 0, 10, 10, 1, 1]  # the unscored box is dropped


def test_a_second_run_skips_what_is_there_and_recomputes_a_damaged_file(written, tiny_root, tiny_saliency):
    out, _ = written
    again = write_features(config(tiny_root, tiny_saliency, out))
    assert all(c["written"] == 0 for c in again["splits"].values())
    victim = sorted((out / "features" / "testing").glob("*.npz"))[0]
    before = victim.read_bytes()
    victim.write_bytes(before[: len(before) // 3])
    repaired = write_features(config(tiny_root, tiny_saliency, out))
    assert repaired["splits"]["testing"]["written"] == 1 and victim.read_bytes() == before


def test_other_settings_or_a_foreign_folder_are_refused_before_compute(written, tiny_root, tiny_saliency, tmp_path):
    out, _ = written
    other = config(tiny_root, tiny_saliency, out)
    other.cells = 3
    with pytest.raises(PreflightError, match="features made with other settings"):
        write_features(other)
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(PreflightError, match="holds no features.json"):
        write_features(config(tiny_root, tiny_saliency, foreign))
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]
    with pytest.raises(PreflightError, match="boxes.detections=DIR"):
        write_features(config(tiny_root, tiny_saliency, tmp_path / "x", source="file"))
    (tmp_path / "empty_detections").mkdir()
    with pytest.raises(PreflightError, match="no detections for 6 of the 6 training videos"):
        write_features(config(tiny_root, tiny_saliency, tmp_path / "y", source="file",
                              detections=str(tmp_path / "empty_detections")))
    assert not (tmp_path / "y").exists()


def test_user_detections_give_the_same_files_as_the_ground_truth(written, tiny_root, tiny_saliency, tmp_path):
    out, _ = written
    detections = tmp_path / "detections"
    for path in (tiny_root / "testing" / "boxes").glob("*/*_boxes.npy"):  # the generator's per-source-frame boxes
        target = detections / path.parent.name / path.name.replace("_boxes", "")
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(path, target)
    cfg = config(tiny_root, tiny_saliency, tmp_path / "from_file", source="file", detections=str(detections))
    cfg.data.train_split, cfg.data.val_split = "testing", None
    write_features(cfg)
    for path in sorted((out / "features" / "testing").glob("*.npz")):
        with np.load(path) as truth, np.load(tmp_path / "from_file" / "features" / "testing" / path.name) as mine:
            assert np.array_equal(truth["det"], mine["det"]) and np.array_equal(truth["data"], mine["data"])


def test_the_app_composes_with_the_bench_preset():
    with initialize_config_dir(config_dir=CONFIGS, version_base="1.3"):
        cfg = to_schema(FeaturesConfig, compose("features_bench"))
    assert cfg.out == "data/features/bench" and cfg.data.root.endswith("bench/dada_small")
    assert cfg.saliency.checkpoint.endswith("bench/saliency/checkpoints/best.pt") and clip_stem("1/002") == "1__002"


def test_the_vgg16_trunk_from_a_weights_file_is_a_backbone(tiny_root, tmp_path):
    from ..vision.test_saliency_models import fake_vgg16_state_dict

    weights = tmp_path / "vgg16.pth"
    torch.save(fake_vgg16_state_dict(), weights)
    cfg = config(tiny_root, None, tmp_path / "vgg")
    cfg.saliency = SaliencyModelConfig(name="mlnet", vgg16_weights=str(weights))
    cfg.data.train_split, cfg.data.val_split = "validation", None  # one small split is enough
    summary = write_features(cfg)
    assert summary["dim"] == 256 + 512 + 512  # MLNet's three VGG-16 taps
    saved = json.loads((tmp_path / "vgg" / "features.json").read_text())["settings"]["backbone"]
    assert saved["vgg16_weights_sha256"] == file_digest(weights) and "pretrained_here" not in saved
    assert not (tmp_path / "vgg" / "saliency").exists()  # nothing pretrained: the trunk is used as it is


def test_bad_user_detections_anywhere_are_refused_before_compute(tiny_root, tiny_saliency, tmp_path):
    detections = tmp_path / "detections"
    for path in (tiny_root / "testing" / "boxes").glob("*/*_boxes.npy"):
        target = detections / path.parent.name / path.name.replace("_boxes", "")
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(path, target)
    last, first = sorted(detections.glob("*/*.npy"))[-1], sorted(detections.glob("*/*.npy"))[0]
    boxes = np.load(last)
    np.save(last, boxes[..., [2, 3, 0, 1, 4, 5]])  # (x2, y2, x1, y1): corners swapped
    boxes = np.load(first)
    boxes[0, 0, 0] = np.nan
    np.save(first, boxes)
    cfg = config(tiny_root, tiny_saliency, tmp_path / "out", source="file", detections=str(detections))
    cfg.data.train_split, cfg.data.val_split = "testing", None
    with pytest.raises(PreflightError) as err:
        write_features(cfg)
    text = str(err.value)
    assert f"{last}: " in text and "are not (x1, y1, x2, y2) with x1 <= x2" in text
    assert f"{first}: detections hold NaN or infinite values" in text
    assert not (tmp_path / "out").exists()


def test_two_video_ids_sharing_a_feature_file_are_refused(monkeypatch, tiny_root, tiny_saliency, tmp_path):
    from types import SimpleNamespace

    import drive.precompute.features as features

    ids = ["Normal/a+b", "Normal/a_b", "Normal/c"]
    monkeypatch.setattr(features, "open_split", lambda data, split, maps=True: SimpleNamespace(
        records=[SimpleNamespace(video_id=i) for i in ids]))
    cfg = config(tiny_root, tiny_saliency, tmp_path / "out")
    problems = features._collision_problems(cfg)
    assert problems and all("video ids 'Normal/a+b' and 'Normal/a_b' both map to the feature file" in p and
                            "Normal__a_b.npz" in p for p in problems)
    ids[1] = "Normal/a-b"
    assert features._collision_problems(cfg) == []
