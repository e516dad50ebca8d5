"""Readers on hand-built fixtures: exact labels, toa, fixations; frames within codec loss."""

import logging

import numpy as np
import pytest
from torch.utils.data import DataLoader, Subset

from drive.data import Clip, FeatureClip, Letterbox, Resize, collate_clips, detect_format, open_dataset

from .builders import H, W, build_dad, build_dad_features, build_dada2000, build_dada_small, frame_value, map_value

TOLERANCE = 6  # intensity levels lost to the codec on flat frames


def red(clip: Clip) -> np.ndarray:
    return clip.frames[:, H // 2, W // 2, 0].astype(int)


def expected_red(indices) -> np.ndarray:
    return np.array([frame_value(k) for k in indices])


@pytest.fixture
def dada_small(tmp_path):
    return build_dada_small(tmp_path / "dada_small")


def test_dada_small_first_row_of_each_id_label_is_kept(dada_small):
    ds = open_dataset(dada_small, "dada_small", "training")
    assert len(ds) == 2
    assert [c.video_id for c in (ds[0], ds[1])] == ["1/001", "2/002"]
    assert [ds[0].meta["start"], ds[1].meta["start"]] == [0, 2]


def test_dada_small_data_aug_keeps_repeated_rows_as_crops(dada_small):
    ds = open_dataset(dada_small, "dada_small", "train", data_aug=True)
    assert len(ds) == 3
    crop = ds[2]
    assert crop.video_id == "1/001" and crop.meta["start"] == 2 and crop.toa == 6


def test_dada_small_frame_k_pairs_with_coordinate_line_k(dada_small):
    clip = open_dataset(dada_small, "dada_small", "training")[0]
    np.testing.assert_allclose(red(clip), expected_red(range(12)), atol=TOLERANCE)
    k = np.arange(12)
    expected = np.stack([k + 1, 2 * k + 1], axis=1).astype(np.float32)
    expected[3] = 0  # line 4 reads "0,0": no fixation
    np.testing.assert_array_equal(clip.fixations, expected)
    np.testing.assert_array_equal(clip.fixation_mask, k != 3)
    assert clip.label == 1 and clip.toa == 8 and clip.fps == 30.0
    np.testing.assert_array_equal(clip.frame_indices, k)


def test_dada_small_frame_interval_samples_frames_fixations_and_toa_alike(dada_small):
    clip = open_dataset(dada_small, "dada_small", "training", frame_interval=3)[1]  # "2/002 0 2 9 -1"
    np.testing.assert_array_equal(clip.frame_indices, [2, 5, 8])
    np.testing.assert_allclose(red(clip), expected_red([2, 5, 8]), atol=TOLERANCE)
    np.testing.assert_array_equal(clip.fixations, [[3, 5], [6, 11], [9, 17]])
    assert clip.label == 0 and clip.toa is None and clip.fps == 10.0
    positive = open_dataset(dada_small, "dada_small", "training", frame_interval=3)[0]
    assert positive.toa == 8 // 3  # the last sampled frame at or before the accident


def test_dada_small_saliency_is_gray_in_unit_range(dada_small):
    clip = open_dataset(dada_small, "dada_small", "training")[0]
    assert clip.saliency.shape == (12, H, W) and clip.saliency.dtype == np.float32
    np.testing.assert_allclose(clip.saliency[:, H // 2, W // 2] * 255, [map_value(k) for k in range(12)], atol=4)
    assert open_dataset(dada_small, "dada_small", "training", saliency=None)[0].saliency is None


def test_dada_small_letterbox_maps_frames_maps_and_fixations_together(dada_small):
    ds = open_dataset(dada_small, "dada_small", "training", transform="letterbox", size=(40, 40),
                      saliency_size=(10, 10))
    clip = ds[0]
    assert clip.frames.shape == (12, 40, 40, 3) and clip.saliency.shape == (12, 10, 10)
    # 24x40 into 40x40: content 24 rows at row offset 8.
    assert (clip.frames[:, :8] == 0).all() and (clip.frames[:, 32:] == 0).all()
    expected = Letterbox((40, 40)).points(np.array([[2.0, 3.0]]), (H, W))[0]
    np.testing.assert_array_equal(clip.fixations[1], expected)
    np.testing.assert_array_equal(clip.fixations[3], [0, 0])  # "no fixation" stays 0 after mapping
    assert clip.meta["content_box"] == (8, 0, 24, 40)  # (top, left, rows, cols) of the picture
    assert open_dataset(dada_small, "dada_small", "training")[0].meta["content_box"] == (0, 0, H, W)


def test_resize_maps_fixations_in_pixels(dada_small):
    clip = open_dataset(dada_small, "dada_small", "training", transform=Resize((48, 80)))[0]
    np.testing.assert_allclose(clip.fixations[2], [6.0, 10.0])  # (3, 5) scaled by 2


def test_dada2000_reads_images_maps_fixations_and_the_accident_frame(tmp_path):
    root = build_dada2000(tmp_path / "dada2000", splits={"train": ["3/014"], "test": ["1/001"]})
    ds = open_dataset(root, "dada2000", "all")
    assert len(ds) == 2
    positive, negative = ds[0], ds[1]
    assert positive.video_id == "1/001" and positive.label == 1 and positive.toa == 3  # image 0004
    assert negative.video_id == "3/014" and negative.label == 0 and negative.toa is None
    np.testing.assert_allclose(red(positive), expected_red(range(6)), atol=TOLERANCE)
    np.testing.assert_allclose(positive.saliency[:, 0, 0] * 255, [map_value(k) for k in range(6)], atol=1)
    np.testing.assert_array_equal(positive.fixations[:3], [[1, 1], [0, 0], [3, 5]])
    np.testing.assert_array_equal(positive.fixation_mask, [True, False, True, True, True, True])
    assert [c.video_id for c in open_dataset(root, "dada2000", "train")] == ["3/014"]
    assert [c.video_id for c in open_dataset(root, "dada2000", "testing")] == ["1/001"]


def test_dad_videos_have_their_accident_at_frame_90(tmp_path):
    root = build_dad(tmp_path / "dad")
    ds = open_dataset(root, "dad", "training", frame_interval=2)
    assert len(ds) == 2
    positive, negative = ds[0], ds[1]
    assert positive.video_id == "training/positive/000001" and positive.toa == 45 and positive.fps == 10.0
    assert negative.label == 0 and negative.toa is None
    assert positive.num_frames == 50 and not positive.fixation_mask.any() and positive.saliency is None
    np.testing.assert_allclose(red(positive)[:5], expected_red([0, 2, 4, 6, 8]), atol=TOLERANCE)


@pytest.mark.parametrize("per_clip", [False, True])
def test_dad_features_both_layouts(tmp_path, per_clip):
    root = build_dad_features(tmp_path / "feat", per_clip=per_clip)
    ds = open_dataset(root, "dad_features", "training")
    assert len(ds) == 2
    items = {item.video_id: item for item in (ds[0], ds[1])}
    pos, neg = items["pos"], items["neg"]
    assert isinstance(pos, FeatureClip)
    assert (pos.label, pos.toa, neg.label, neg.toa) == (1, 90, 0, None)
    assert pos.features.shape == (100, 3, 4) and pos.detections.shape == (100, 2, 6)
    np.testing.assert_allclose(neg.features[7, 2], 1007.02, rtol=1e-6)


def test_auto_detects_and_says_which_layout(tmp_path, caplog):
    roots = {
        "dada_small": build_dada_small(tmp_path / "a"),
        "dad": build_dad(tmp_path / "b"),
        "dada2000": build_dada2000(tmp_path / "c"),
        "dad_features": build_dad_features(tmp_path / "d"),
    }
    for name, root in roots.items():
        assert detect_format(root) == name
    with caplog.at_level(logging.INFO, logger="drive.data"):
        ds = open_dataset(roots["dad"], "auto", "training")
    assert ds.format == "dad" and "detected the dad layout" in caplog.text


def test_dataloader_with_workers_and_collate(dada_small):
    ds = open_dataset(dada_small, "dada_small", "training", data_aug=True)
    clips = list(DataLoader(ds, batch_size=None, num_workers=2))
    assert [c.video_id for c in clips] == ["1/001", "2/002", "1/001"]
    np.testing.assert_array_equal(clips[0].fixations, ds[0].fixations)
    same_length = Subset(ds, [0, 0])  # two 12-frame clips
    batch = next(iter(DataLoader(same_length, batch_size=2, num_workers=1, collate_fn=collate_clips)))
    assert batch["frames"].shape == (2, 12, H, W, 3) and batch["video_id"] == ["1/001", "1/001"]
    with pytest.raises(ValueError, match="different shapes"):
        collate_clips([ds[0], ds[2]])  # 12 and 10 frames


def test_collate_stacks_equal_clips(dada_small):
    ds = open_dataset(dada_small, "dada_small", "training", data_aug=True)
    batch = collate_clips([ds[0], ds[0]])
    assert batch["frames"].shape == (2, 12, H, W, 3)
    assert batch["toa"].tolist() == [8, 8] and batch["label"].tolist() == [1, 1]
    assert batch["saliency"].shape == (2, 12, H, W)
