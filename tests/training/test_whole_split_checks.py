"""Every clip of every split is checked before compute, not only the first: a bad test clip stops a run before
its first epoch, naming the file; damaged and wrong files are named; nothing wrong is taken silently."""

from __future__ import annotations

import json
import shutil
import zipfile

import numpy as np
import pytest

from drive.baselines import BaselineConfig
from drive.data import open_dataset
from drive.data.errors import DatasetError
from drive.data.validate import validate
from drive.runs.preflight import PreflightError
from drive.training.anticipators import BaselineLoop, BaselineRunConfig, FeatureDataConfig, train_baseline

from ..baselines.builders import write_feature_dataset


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    return write_feature_dataset(tmp_path_factory.mktemp("clean"), train=8, val=4, test=4)


@pytest.fixture
def features(clean, tmp_path):
    return shutil.copytree(clean, tmp_path / "features")


def config(root, **data) -> BaselineRunConfig:
    return BaselineRunConfig(data=FeatureDataConfig(root=str(root), **data),
                             baseline=BaselineConfig(name="dsa", embed_dim=8, hidden_dim=8, att_dim=8),
                             train=BaselineLoop(epochs=1, batch_clips=4))


def edit(path, change) -> None:
    arrays = dict(np.load(path))
    change(arrays)
    np.savez(path, **arrays)


def refused(root, tmp_path, *needles, **data) -> str:
    """The run is refused before any compute (no checkpoint, no results), naming what is wrong."""
    with pytest.raises(PreflightError) as err:
        train_baseline(config(root, **data), tmp_path / "run")
    text = str(err.value)
    for needle in needles:
        assert needle in text, text
    assert not (tmp_path / "run" / "checkpoints").exists() and not (tmp_path / "run" / "results.json").exists()
    return text


def nan_data(a):
    a["data"][2, 1, 3] = np.nan


def no_frames(a):
    a["data"], a["det"] = a["data"][:0], a["det"][:0]


def narrow(a):
    a["data"] = a["data"][..., :5]


def nan_det(a):
    a["det"][1, 0, 0] = np.nan


def swapped_corners(a):
    a["det"][3, 1, :4] = a["det"][3, 1, [2, 3, 0, 1]]


@pytest.mark.parametrize(("split", "change", "needle"), [
    ("testing", nan_data, "data holds NaN or inf values"),
    ("testing", no_frames, "data has no frames"),
    ("training", nan_data, "data holds NaN or inf values"),
    ("training", no_frames, "data has no frames"),  # a negative (clip 0) with no frames, too
    ("training", narrow, "features of (slots, dim) (4, 5), but the split's first clip has (4, 8)"),
    ("training", nan_det, "detections hold NaN or inf values"),
    ("validation", swapped_corners, "box(es) are not (x1, y1, x2, y2) with x1 <= x2 and y1 <= y2, e.g. step 3"),
])
def test_a_bad_clip_anywhere_is_refused_before_compute_naming_its_file(features, tmp_path, split, change, needle):
    path = features / "features" / split / "clip_002.npz"
    edit(path, change)
    refused(features, tmp_path, f"{path}: ", needle)
    assert any(line.startswith(f"{path}: ") and needle in line for line in validate(features, "dad_features"))


@pytest.mark.parametrize("damage", ["truncated", "empty", "crc"])
def test_a_damaged_feature_file_is_named(features, tmp_path, damage):
    path = features / "features" / "testing" / "clip_001.npz"
    raw = bytearray(path.read_bytes())
    if damage == "truncated":
        raw = raw[: len(raw) // 2]
    elif damage == "empty":
        raw = bytearray()
    else:
        info = zipfile.ZipFile(path).getinfo("data.npy")
        raw[info.header_offset + 30 + len(info.filename) + len(info.extra) + 200] ^= 255
    path.write_bytes(bytes(raw))
    problems = validate(features, "dad_features")
    assert any(line.startswith(f"{path}: unreadable feature file") for line in problems), problems
    refused(features, tmp_path, f"{path}: unreadable feature file")


def test_a_feature_file_missing_from_a_drive_features_folder_is_refused(features, tmp_path):
    counts = {split: {"clips": n} for split, n in (("training", 8), ("validation", 4), ("testing", 4))}
    (features / "features.json").write_text(json.dumps({"complete": True, "summary": {"splits": counts}}))
    assert len(open_dataset(features, "dad_features", "testing")) == 4
    (features / "features" / "testing" / "clip_003.npz").unlink()
    with pytest.raises(DatasetError, match="lists 4 testing clips but .* holds 3 feature files"):
        open_dataset(features, "dad_features", "testing")
    assert any("lists 4 testing clips" in line for line in validate(features, "dad_features"))
    refused(features, tmp_path, "lists 4 testing clips")


def test_a_hold_out_that_leaves_no_training_clip_is_refused(tmp_path):
    root = write_feature_dataset(tmp_path / "two", train=2, val=2, test=2)
    refused(root, tmp_path, "holds out 2 of its 2 clips (at least one per class), leaving none to train on",
            val_split=None)


def test_a_knob_the_model_does_not_read_is_refused(clean, tmp_path):
    cfg = config(clean)
    cfg.baseline.temporal_window = 3
    with pytest.raises(PreflightError, match="baseline.temporal_window=3 has no effect on baseline=dsa: only dsta "
                                             "reads it"):
        train_baseline(cfg, tmp_path / "run")
