"""The synthetic ccd and a3d layouts: what the generator writes is what the readers return, the stand-in
descriptors are the documented ones, and the validators pass on it and name what is broken."""

import shutil

import numpy as np
import pytest

from drive.data import DatasetError, open_dataset
from drive.data.registry import layouts_at, nested_layouts
from drive.data.synthetic.features import OBJECTS, describe, grid_size, object_features
from drive.data.synthetic.generator import feature_clip, write_boxes
from drive.data.synthetic.pipeline import load_preset, synthesize
from drive.data.validate import validate


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = np.mean((a.astype(float) - b.astype(float)) ** 2)
    return float(10 * np.log10(255**2 / max(mse, 1e-12)))


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    cfg = load_preset("tiny_features")
    out = tmp_path_factory.mktemp("tiny_features")
    assert synthesize(cfg, out, echo=lambda line: None) == []  # every layout validates clean
    return cfg, out


def jobs(cfg, layout: str, split: str) -> list[tuple[int, int]]:
    """(label, index) of a split's clips in generation order (the index runs over every split)."""
    splits = getattr(cfg, layout).splits
    found, index = [], 0
    for name, counts in splits.items():
        for label, count in ((1, counts.positives), (0, counts.negatives)):
            for _ in range(count):
                if name == split:
                    found.append((label, index))
                index += 1
    return found


def test_descriptor_is_grid_colours_then_box_geometry_then_zeros():
    frame = np.zeros((10, 20, 3), np.uint8)
    frame[:, :10] = (255, 0, 0)
    frame[:, 10:] = (0, 0, 255)
    assert grid_size(32) == 3 and grid_size(17) == 2 and grid_size(8) == 1
    with pytest.raises(ValueError, match="feature_dim must be at least 8"):
        grid_size(7)
    d = describe(frame, np.array([0, 0, 20, 10]), 20)
    assert d.shape == (20,) and d.dtype == np.float32
    np.testing.assert_allclose(d[:12].reshape(2, 2, 3), [[[1, 0, 0], [0, 0, 1]], [[1, 0, 0], [0, 0, 1]]])
    np.testing.assert_allclose(d[12:17], [0, 0, 1, 1, 1])
    assert (d[17:] == 0).all()
    right = describe(frame, np.array([12.5, 2, 18, 6]), 8)
    np.testing.assert_allclose(right, [0, 0, 1, 12.5 / 20, 0.2, 0.9, 0.6, 5.5 * 4 / 200], rtol=1e-6)


def test_objects_are_the_visible_boxes_largest_first_zero_padded():
    frames = np.full((2, 10, 20, 3), 128, np.uint8)
    boxes = np.zeros((2, 3, 6), np.float32)
    boxes[0, 0] = (0, 0, 2, 2, 1, 1)  # small
    boxes[0, 2] = (5, 1, 15, 9, 1, 3)  # large
    features, detections = object_features(frames, boxes, 8)
    assert features.shape == (2, 1 + OBJECTS, 8) and detections.shape == (2, OBJECTS, 6)
    np.testing.assert_array_equal(detections[0, :2], boxes[0, [2, 0]])
    assert (detections[0, 2:] == 0).all() and (features[0, 3:] == 0).all() and (detections[1] == 0).all()
    np.testing.assert_allclose(features[:, 0, :3], 128 / 255, rtol=1e-6)  # object 0: the whole frame
    np.testing.assert_array_equal(features[0, 1], describe(frames[0], boxes[0, 2], 8))


def test_generated_layouts_are_detected(generated):
    _, out = generated
    assert layouts_at(out / "ccd") == ["ccd"] and layouts_at(out / "a3d") == ["a3d_features"]
    assert [layout for _, layout in nested_layouts(out)] == ["a3d_features", "ccd"]


def test_ccd_videos_and_features_read_back_what_was_generated(generated):
    cfg, out = generated
    videos = open_dataset(out / "ccd", "ccd", "training")
    feats = open_dataset(out / "ccd", "ccd_features", "training")
    expected = [(label, *feature_clip(cfg, "ccd", "training", label, index)) for label, index in
                jobs(cfg, "ccd", "training")]
    assert [c.video_id for c in feats] == [f"{'positive' if label else 'negative'}/{name}"
                                           for label, name, _ in expected]
    for clip, item, (label, name, source) in zip(videos, feats, expected, strict=True):
        assert clip.video_id == f"{'Crash-1500' if label else 'Normal'}/{name}"
        assert (clip.label, clip.toa, clip.fps, clip.num_frames) == (label, source.toa, 10.0, 50)
        assert item.toa == source.toa and item.fps == 10.0 and item.meta["ID"] == name
        assert psnr(clip.frames, source.frames) > 27
        np.testing.assert_array_equal(clip.meta["boxes"], source.meta["boxes"])
        np.testing.assert_allclose(clip.risk, source.risk, atol=1e-4)
        features, detections = object_features(source.frames, source.meta["boxes"], cfg.feature_dim)
        np.testing.assert_array_equal(item.features, features)
        np.testing.assert_array_equal(item.detections, detections)
        assert item.features.shape == (50, 20, 32)


def test_a3d_features_read_back_what_was_generated(generated):
    cfg, out = generated
    ds = open_dataset(out / "a3d", "a3d_features", "testing")
    expected = [(label, *feature_clip(cfg, "a3d", "testing", label, index)) for label, index in
                jobs(cfg, "a3d", "testing")]
    assert ds.labels == [1, 0]
    for item, (label, name, source) in zip(ds, expected, strict=True):
        assert item.video_id == f"{'positive' if label else 'negative'}/{name}"
        assert (item.label, item.toa, item.fps) == (label, source.toa, 20.0)
        features, detections = object_features(source.frames, source.meta["boxes"], cfg.feature_dim)
        np.testing.assert_array_equal(item.features, features)
        np.testing.assert_array_equal(item.detections, detections)
    labels = (out / "a3d" / "frame_labels" / f"{expected[0][1]}.txt").read_text().splitlines()
    assert labels[expected[0][2].toa] == f"{expected[0][2].toa} 1" and labels[expected[0][2].toa - 1].endswith(" 0")


def test_ccd_boxes_backfill_and_a_broken_generated_file(generated, tmp_path):
    cfg, out = generated
    copy = tmp_path / "data"
    shutil.copytree(out, copy)
    boxes = sorted((copy / "ccd" / "boxes").rglob("*.npy"))
    original = boxes[0].read_bytes()
    boxes[0].unlink()
    assert write_boxes(cfg, copy) == {"ccd": 1}
    assert boxes[0].read_bytes() == original
    listing = copy / "ccd" / "vgg16_features" / "test.txt"
    first = listing.read_text().splitlines()[0]
    listing.write_text(first.replace(" 1", " 0") + "\n")
    problems = validate(copy / "ccd", "ccd_features")
    assert any(p.startswith(f"{listing}:1: {first.split()[0]} is listed with label 0 but its one-hot labels say 1")
               for p in problems)
    pickle = copy / "a3d" / "detections" / "positive" / "000001.pkl"  # the training positive
    pickle.write_bytes(pickle.read_bytes()[:40])
    with pytest.raises(DatasetError, match=f"{pickle}: not a readable pickle"):
        open_dataset(copy / "a3d", "a3d_features", "training")[0]
