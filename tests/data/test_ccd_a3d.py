"""CCD (videos and features) and A3D (UString's processed features): the readers on hand-built fixtures, layout
detection beside DAD, and one DatasetError / validator line naming the file and line for each broken input."""

from __future__ import annotations

import os
import pickle
import re
from pathlib import Path

import numpy as np
import pytest

from drive.data import DatasetError, FeatureClip, detect_format, open_dataset
from drive.data.ccd import parse_crash_line
from drive.data.registry import layouts_at
from drive.data.safe_pickle import load_array_pickle
from drive.data.validate import check_splits, validate

from .builders import (
    build_a3d_features,
    build_ccd_features,
    build_ccd_videos,
    build_dad,
    build_dad_features,
    ccd_arrays,
    crash_line,
)


def at(path: Path, line: int | None = None) -> str:
    return re.escape(str(path) if line is None else f"{path}:{line}") + ": "


def assert_problem(problems: list[str], pattern: str) -> None:
    assert any(re.match(pattern, line) for line in problems), f"no line matches {pattern!r} in {problems}"


def rewrite_line(path: Path, line: int, text: str) -> None:
    lines = path.read_text().splitlines()
    lines[line - 1] = text
    path.write_text("\n".join(lines) + "\n")


# ------------------------------------------------------------------------------------------------ clean fixtures


def test_ccd_features_read_with_toa_from_crash_1500(tmp_path):
    root = build_ccd_features(tmp_path / "ccd")
    assert validate(root, "ccd_features") == []
    train = open_dataset(root, "ccd_features", "training")
    assert train.labels == [1, 0, 0] and len(train) == 3
    clip = train[0]
    assert isinstance(clip, FeatureClip)
    assert clip.video_id == "positive/000001" and clip.label == 1 and clip.toa == 30 and clip.fps == 10.0
    assert clip.features.shape == (50, 3, 4) and clip.features.dtype == np.float32
    assert clip.features[7, 2, 0] == pytest.approx(100 + 7 + 0.02)
    assert clip.detections.shape == (50, 2, 6)
    assert clip.meta["source"] == f"{root}/vgg16_features/train.txt:1" and clip.meta["ID"] == "clip"
    assert train[1].toa is None and train[1].video_id == "negative/000001"
    test = open_dataset(root, "ccd_features", "test")
    assert test[0].toa == 1, "a first label at frame 0 is clipped to 1, as UString does"


def test_ccd_features_without_crash_1500_need_a_fixed_toa(tmp_path):
    root = build_ccd_features(tmp_path / "ccd", annotate=False)
    with pytest.raises(DatasetError, match=at(root / "videos" / "Crash-1500.txt") + "not found: .*pass toa="):
        open_dataset(root, "ccd_features", "training")
    assert open_dataset(root, "ccd_features", "training", toa=40)[0].toa == 40
    assert_problem(validate(root, "ccd_features"), at(root / "videos" / "Crash-1500.txt") + "not found")


def test_ccd_videos_read_with_splits_from_the_lists_or_by_name(tmp_path):
    root = build_ccd_videos(tmp_path / "ccd", crash=("000001", "000002", "000004", "000005", "000006"),
                            normal=("000001", "000003"))
    assert validate(root, "ccd") == []
    every = open_dataset(root, "ccd", "all")
    assert [c.video_id for c in every.records][:2] == ["Crash-1500/000001", "Crash-1500/000002"]
    clip = every[1]
    assert clip.num_frames == 50 and clip.fps == 10.0 and clip.label == 1 and clip.toa == 31
    assert clip.meta["toa_source"] == f"{root}/videos/Crash-1500.txt:2"
    by_name = open_dataset(root, "ccd", "training", frame_interval=5)
    assert [r.video_id for r in by_name.records] == ["Crash-1500/000001", "Crash-1500/000002", "Crash-1500/000004",
                                                     "Crash-1500/000005", "Normal/000001"]
    assert by_name[0].toa == 30 // 5 and by_name[0].num_frames == 10
    assert [r.video_id for r in open_dataset(root, "ccd", "testing").records] == ["Crash-1500/000006",
                                                                                  "Normal/000003"]
    build_ccd_features(root)  # adds the lists: they decide the splits now
    listed = open_dataset(root, "ccd", "training")
    assert [r.video_id for r in listed.records] == ["Crash-1500/000001", "Normal/000001", "Normal/000003"]
    assert listed.records[1].source == f"{root}/vgg16_features/train.txt:2"
    assert check_splits(root, "ccd", {"train": "training", "test": "testing"}) == []


def test_a3d_features_read_with_toa_from_frame_labels_and_safe_pickles(tmp_path):
    root = build_a3d_features(tmp_path / "a3d")
    assert validate(root, "a3d_features") == []
    train = open_dataset(root, "a3d_features", "training")
    clip = train[0]
    assert (clip.video_id, clip.label, clip.toa, clip.fps) == ("positive/a01", 1, 70, 20.0)
    assert clip.features.shape == (100, 3, 4) and clip.features[5, 1, 3] == 15.0
    assert clip.detections.shape == (100, 2, 6) and (clip.detections == 10.0).all()
    assert train[1].toa is None
    assert open_dataset(root, "a3d_features", "testing")[0].toa == 1, "toa is at least 1"


def test_layouts_are_told_apart_from_dad(tmp_path):
    dad = build_dad(tmp_path / "dad", frames=3)
    dad_features = build_dad_features(tmp_path / "dad_features", per_clip=True)
    ccd = build_ccd_features(build_ccd_videos(tmp_path / "ccd", frames=3))
    ccd_features = build_ccd_features(tmp_path / "ccd_features")
    (ccd_features / "videos" / "Crash-1500.txt").unlink()  # a features download with only the lists
    a3d = build_a3d_features(tmp_path / "a3d")
    assert [layouts_at(p) for p in (dad, dad_features, ccd, ccd_features, a3d)] == [
        ["dad"], ["dad_features"], ["ccd"], ["ccd_features"], ["a3d_features"]]
    assert detect_format(a3d) == "a3d_features"
    with_annotation = build_ccd_features(tmp_path / "ccd_annotated")  # videos/ holds only Crash-1500.txt
    assert layouts_at(with_annotation) == ["ccd_features"]


# ------------------------------------------------------------------------------------------------ bad input: CCD


def test_ccd_list_line_naming_a_missing_file(tmp_path):
    root = build_ccd_features(tmp_path / "ccd")
    listing = root / "vgg16_features" / "train.txt"
    rewrite_line(listing, 2, "negative/000009.npz 0")
    message = at(listing, 2) + r"negative/000009.npz: feature file not found"
    with pytest.raises(DatasetError, match=message):
        open_dataset(root, "ccd_features", "training")
    assert_problem(validate(root, "ccd_features"), message)


def test_ccd_list_label_disagreeing_with_the_file(tmp_path):
    root = build_ccd_features(tmp_path / "ccd")
    listing = root / "vgg16_features" / "train.txt"
    rewrite_line(listing, 3, "negative/000003.npz 1")
    message = at(listing, 3) + r"negative/000003.npz is listed with label 1 but its one-hot labels say 0"
    with pytest.raises(DatasetError, match=message):
        open_dataset(root, "ccd_features", "training")
    assert_problem(validate(root, "ccd_features"), message)


@pytest.mark.parametrize("text, message", [
    ("positive/000001.npz", r"expected '<relpath>.npz <label>', got 'positive/000001.npz'"),
    ("positive/000001.npz 2", r"label must be 0 or 1, got '2'"),
    ("positive/000001.npy 1", r"expected a .npz path, got 'positive/000001.npy'"),
    ("../positive/000001.npz 1", r"id '\.\./positive/000001.npz' is empty, absolute or escapes"),
    ("negative/000001.npz 0", r"negative/000001.npz listed twice \(first on line 2\)"),
])
def test_ccd_malformed_list_line(tmp_path, text, message):
    root = build_ccd_features(tmp_path / "ccd")
    listing = root / "vgg16_features" / "train.txt"
    rewrite_line(listing, 1 if "twice" not in message else 3, text)
    line = 3 if "twice" in message else 1
    with pytest.raises(DatasetError, match=at(listing, line) + message):
        open_dataset(root, "ccd_features", "training")
    assert_problem(validate(root, "ccd_features"), at(listing, line) + message)


@pytest.mark.parametrize("text, message", [
    ("000001;[0,1];285", r"expected 'vidname,\[frame labels\],startframe"),
    (crash_line("000001", 30).replace("[0,", "[x,", 1), r"frame labels must be integers 0/1"),
    (crash_line("000001", 30, frames=49), r"expected 50 frame labels, got 49"),
    (crash_line("000001", 30).replace(",1,", ",2,", 1), r"frame labels must be 0 or 1, got \[2\]"),
    (crash_line("000001", 50), r"video 000001 has no frame labelled 1"),
    (crash_line("000001", 30).removesuffix(",Yes"), r"expected 5 fields after the labels .*, got 4"),
])
def test_ccd_malformed_crash_1500_line(tmp_path, text, message):
    root = build_ccd_features(tmp_path / "ccd")
    annotation = root / "videos" / "Crash-1500.txt"
    rewrite_line(annotation, 2, text)
    with pytest.raises(DatasetError, match=at(annotation, 2) + message):
        open_dataset(root, "ccd_features", "training")
    assert_problem(validate(root, "ccd_features"), at(annotation, 2) + message)


def test_crash_1500_toa_is_the_first_positive_frame_clipped_to_1_49():
    assert parse_crash_line(Path("c.txt"), crash_line("7", 12), 1).toa == 12
    assert parse_crash_line(Path("c.txt"), crash_line("7", 0), 1).toa == 1
    assert parse_crash_line(Path("c.txt"), crash_line("7", 49), 1).toa == 49
    spaced = parse_crash_line(Path("c.txt"), crash_line("7", 3).replace(",0", ", 0").replace(",1", ", 1"), 1)
    assert spaced.toa == 3 and spaced.meta["egoinvolve"] == "Yes"


def test_ccd_positive_without_an_annotation_line_and_duplicate_lines(tmp_path):
    root = build_ccd_features(tmp_path / "ccd")
    annotation = root / "videos" / "Crash-1500.txt"
    annotation.write_text(crash_line("000002", 5) + "\n" + crash_line("000002", 6) + "\n")
    listing = root / "vgg16_features" / "train.txt"
    with pytest.raises(DatasetError, match=at(annotation, 2) + r"video 000002 annotated twice \(first on line 1\)"):
        open_dataset(root, "ccd_features", "training")
    annotation.write_text(crash_line("000002", 5) + "\n")
    message = at(listing, 1) + r"positive 000001 has no line in .*Crash-1500.txt"
    with pytest.raises(DatasetError, match=message):
        open_dataset(root, "ccd_features", "training")
    assert_problem(validate(root, "ccd_features"), at(listing, 1) + r"positive positive/000001.npz has no line")


@pytest.mark.parametrize("change, message", [
    ({"data": np.zeros((49, 3, 4), np.float32)}, r"data must be \(50, N, D\) per clip, got \(49, 3, 4\)"),
    ({"det": np.ones((50, 3, 6), np.float32)}, r"detections must be \(50, 2, 6\) to match features"),
    ({"data": np.full((50, 3, 4), np.nan, np.float32)}, r"data holds NaN or inf values"),
    ({"labels": np.array([1, 1])}, r"labels must be one-hot of length 2, got \[1, 1\]"),
])
def test_ccd_feature_file_with_wrong_arrays(tmp_path, change, message):
    root = build_ccd_features(tmp_path / "ccd")
    file = root / "vgg16_features" / "positive" / "000001.npz"
    np.savez(file, **{**ccd_arrays(100.0, 1), **change})
    with pytest.raises(DatasetError, match=at(file) + message):
        open_dataset(root, "ccd_features", "training")[0]
    assert_problem(validate(root, "ccd_features"), at(file) + message)


@pytest.mark.parametrize("damage", ["truncated", "empty"])
def test_a_damaged_ccd_feature_file_is_named(tmp_path, damage):
    root = build_ccd_features(tmp_path / "ccd")
    file = root / "vgg16_features" / "positive" / "000001.npz"
    file.write_bytes(file.read_bytes()[:200] if damage == "truncated" else b"")
    message = at(file) + "unreadable feature file"
    with pytest.raises(DatasetError, match=message):
        open_dataset(root, "ccd_features", "training")[0]
    assert_problem(validate(root, "ccd_features"), message)


@pytest.mark.parametrize("boxes", [[30.0, 5.0, 10.0, 20.0, 1.0, 1.0], [5.0, 25.0, 30.0, 10.0, 1.0, 1.0]])
def test_ccd_detections_with_corners_out_of_order_are_refused(tmp_path, boxes):
    root = build_ccd_features(tmp_path / "ccd")
    file = root / "vgg16_features" / "positive" / "000001.npz"
    arrays = ccd_arrays(100.0, 1)
    arrays["det"] = arrays["det"].copy()
    arrays["det"][7, 1] = boxes
    np.savez(file, **arrays)
    message = at(file) + r"1 box\(es\) are not \(x1, y1, x2, y2\) with x1 <= x2 and y1 <= y2, e.g. step 7, slot 1"
    with pytest.raises(DatasetError, match=message):
        open_dataset(root, "ccd_features", "training")[0]
    assert_problem(validate(root, "ccd_features"), message)


def test_ccd_feature_file_missing_an_array(tmp_path):
    root = build_ccd_features(tmp_path / "ccd")
    file = root / "vgg16_features" / "negative" / "000001.npz"
    arrays = ccd_arrays(300.0, 0)
    del arrays["data"]
    np.savez(file, **arrays)
    message = at(file) + r"missing array\(s\) \['data'\]"
    with pytest.raises(DatasetError, match=message):
        open_dataset(root, "ccd_features", "training")[1]
    assert_problem(validate(root, "ccd_features"), message)


def test_ccd_videos_bad_inputs(tmp_path):
    root = build_ccd_videos(tmp_path / "ccd")
    annotation = root / "videos" / "Crash-1500.txt"
    short = root / "videos" / "Normal" / "000003.mp4"
    from .builders import make_frames, write_avi

    write_avi(short, make_frames(20), 10.0, "mp4v")
    with annotation.open("a") as handle:
        handle.write(crash_line("000009", 10) + "\n")
    problems = validate(root, "ccd")
    assert_problem(problems, at(short) + r"has 20 frames, fewer than the 50 that a CCD clip needs")
    assert_problem(problems, at(annotation, 3) + r"video 000009 has no file Crash-1500/000009.mp4")
    with pytest.raises(DatasetError, match=at(short) + r"video has 20 frames, but frame 20 was asked for"):
        open_dataset(root, "ccd", "all")[3]
    annotation.write_text(crash_line("000002", 4) + "\n")
    with pytest.raises(DatasetError, match=at(annotation.parent / "Crash-1500") + r"positive 000001 has no line"):
        open_dataset(root, "ccd", "all")
    assert_problem(validate(root, "ccd"), at(annotation) + r"no line for the accident video .*000001.mp4")


# ------------------------------------------------------------------------------------------------ bad input: A3D


class Exploit:
    """Unpickling an instance runs os.system: what a hostile .pkl can do to a plain pickle.load."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def test_a_pickle_of_anything_but_arrays_is_refused_without_running_it(tmp_path):
    root = build_a3d_features(tmp_path / "a3d")
    marker = tmp_path / "ran"
    detections = root / "detections" / "positive" / "a01.pkl"
    detections.write_bytes(pickle.dumps(Exploit(marker)))
    message = at(detections) + r"refused to unpickle (posix|os)\.system"
    with pytest.raises(DatasetError, match=message):
        open_dataset(root, "a3d_features", "training")[0]
    assert_problem(validate(root, "a3d_features"), message)
    assert not marker.exists()
    detections.write_bytes(pickle.dumps({"boxes": np.zeros(3)}))
    with pytest.raises(DatasetError, match=at(detections) + r"holds a dict that is not a rectangular array"):
        load_array_pickle(detections)
    detections.write_bytes(pickle.dumps(np.zeros(3))[:-5])
    with pytest.raises(DatasetError, match=at(detections) + r"not a readable pickle"):
        load_array_pickle(detections)


@pytest.mark.parametrize("protocol", [0, 2, 4, 5])
def test_array_pickles_of_every_protocol_and_lists_of_them_load(tmp_path, protocol):
    path = tmp_path / "det.pkl"
    array = np.arange(24, dtype=np.float64).reshape(2, 2, 6)
    path.write_bytes(pickle.dumps(array, protocol=protocol))
    np.testing.assert_array_equal(load_array_pickle(path), array.astype(np.float32))
    path.write_bytes(pickle.dumps([array[0], array[1]], protocol=protocol))
    assert load_array_pickle(path).shape == (2, 2, 6)
    path.write_bytes(pickle.dumps([[[float(v) for v in row] for row in frame] for frame in array], protocol=protocol))
    assert load_array_pickle(path).shape == (2, 2, 6)
    path.write_bytes(pickle.dumps([np.float64(1.5), np.float32(2)], protocol=protocol))
    assert load_array_pickle(path).tolist() == [1.5, 2.0]


def test_a3d_missing_files_and_label_mismatch(tmp_path):
    root = build_a3d_features(tmp_path / "a3d")
    listing = root / "vgg16_features" / "train.txt"
    (root / "detections" / "negative" / "n01.pkl").unlink()
    message = at(listing, 2) + r"negative/n01.npz: detection file not found"
    with pytest.raises(DatasetError, match=message):
        open_dataset(root, "a3d_features", "training")
    assert_problem(validate(root, "a3d_features"), message)
    rewrite_line(listing, 2, "negative/n01.npz 1")
    message = at(listing, 2) + r"negative/n01.npz is labelled 1 but lies under negative/"
    with pytest.raises(DatasetError, match=message):
        open_dataset(root, "a3d_features", "training")
    assert_problem(validate(root, "a3d_features"), message)
    (root / "frame_labels" / "a01.txt").unlink()
    assert_problem(validate(root, "a3d_features"), at(listing, 1) + r"positive/a01.npz: frame labels not found")


@pytest.mark.parametrize("text, message", [
    ("3", r"expected '<frame> <label>', got '3'"),
    ("3 x", r"frame and label must be integers, got '3 x'"),
    ("3 2", r"label must be 0 or 1, got 2"),
    ("100 1", r"frame 100 outside the clip's 100 frames"),
])
def test_a3d_malformed_frame_labels(tmp_path, text, message):
    root = build_a3d_features(tmp_path / "a3d")
    labels = root / "frame_labels" / "a01.txt"
    rewrite_line(labels, 4, text)
    with pytest.raises(DatasetError, match=at(labels, 4) + message):
        open_dataset(root, "a3d_features", "training")
    assert_problem(validate(root, "a3d_features"), at(labels, 4) + message)


def test_a3d_positive_without_a_label_1_and_wrong_shapes(tmp_path):
    root = build_a3d_features(tmp_path / "a3d")
    labels = root / "frame_labels" / "a01.txt"
    labels.write_text("".join(f"{k} 0\n" for k in range(100)))
    with pytest.raises(DatasetError, match=at(labels) + r"no frame labelled 1"):
        open_dataset(root, "a3d_features", "training")
    root = build_a3d_features(tmp_path / "a3d2")
    detections = root / "detections" / "negative" / "n01.pkl"
    detections.write_bytes(pickle.dumps(np.zeros((100, 5, 6), np.float32)))
    message = at(detections) + r"detections must be \(100, 2, 6\) to match features \(100, 3, 4\), got \(100, 5, 6\)"
    with pytest.raises(DatasetError, match=message):
        open_dataset(root, "a3d_features", "training")[1]
    assert_problem(validate(root, "a3d_features"), message)
    features = root / "vgg16_features" / "positive" / "a01.npz"
    np.savez(features, data=np.zeros((100, 3, 4), np.float32))
    message = at(features) + r"missing array\(s\) \['features'\]"
    with pytest.raises(DatasetError, match=message):
        open_dataset(root, "a3d_features", "training")[0]
    assert_problem(validate(root, "a3d_features"), message)
