"""drive-features checks everything before it makes anything: the ground-truth boxes of every clip of every split
it reads, the simulated detector's false-positive rate against the slots a frame keeps; and a run that stops
before its first clip leaves nothing that refuses the corrected command."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

import drive.precompute.features as features
from drive.precompute.detector import DetectorConfig, detector_problems
from drive.precompute.features import write_features
from drive.runs.preflight import PreflightError

from .test_features import config


@pytest.fixture
def copied(tiny_root, tmp_path):
    """A copy of the tiny dataset this test may damage."""
    root = tmp_path / "data" / "dada_small"
    shutil.copytree(tiny_root, root)
    return root


def one_split(cfg):
    cfg.data.train_split, cfg.data.val_split = "testing", None  # the smallest split alone
    return cfg


@pytest.mark.parametrize("source", ["synthetic", "simulated"])
def test_clips_without_ground_truth_boxes_in_any_split_are_named_before_any_folder(copied, tiny_saliency, tmp_path,
                                                                                   source):
    later = sorted((copied / "training" / "boxes").glob("*/*_boxes.npy"))[-1]  # not the first training clip
    tested = sorted((copied / "testing" / "boxes").glob("*/*_boxes.npy"))[0]
    later.unlink()
    tested.unlink()
    out = tmp_path / "out"
    with pytest.raises(PreflightError) as caught:
        write_features(config(copied, tiny_saliency, out, source=source))
    text = str(caught.value)  # the data check's: each split's boxes are there for every clip or for none
    for path, split in ((later, "training"), (tested, "testing")):
        assert f"{path}: no such file, but " in text and f"clips of split {split!r} have their boxes file" in text
    assert "boxes_only=true" in text and len(caught.value.problems) == 2
    assert not out.exists()


def test_a_damaged_boxes_file_is_named_before_any_folder(copied, tiny_saliency, tmp_path):
    damaged = sorted((copied / "validation" / "boxes").glob("*/*_boxes.npy"))[-1]
    np.save(damaged, np.load(damaged)[:2])  # rows for two frames only
    out = tmp_path / "out"
    with pytest.raises(PreflightError, match=f"{damaged}: has 2 rows but frame .* \\(the ground-truth boxes of clip"):
        write_features(config(copied, tiny_saliency, out))
    assert not out.exists()


def test_a_reader_without_ground_truth_boxes_is_refused_once(monkeypatch, tiny_root, tiny_saliency, tmp_path):
    from types import SimpleNamespace

    records = [SimpleNamespace(video_id=f"Normal/{i}", sampled_indices=lambda interval: np.arange(3)) for i in "ab"]
    monkeypatch.setattr(features, "open_split", lambda data, split, maps=True: SimpleNamespace(
        records=records, boxes_path=lambda record: None))
    problems = features._ground_truth_problems(config(tiny_root, tiny_saliency, tmp_path / "out"))
    assert len(problems) == 1 and "reader has no ground-truth boxes for its clips" in problems[0]
    assert "boxes.source=file" in problems[0]


def test_false_positives_are_bounded_by_the_slots_before_any_folder(tiny_root, tiny_saliency, tmp_path):
    out = tmp_path / "out"
    cfg = config(tiny_root, tiny_saliency, out, source="simulated", simulated=DetectorConfig(false_positives=1e8))
    with pytest.raises(PreflightError, match=r"boxes.simulated.false_positives=1e\+08 must be at most "
                                             r"boxes.max_objects=4"):
        write_features(cfg)
    assert not out.exists()
    assert detector_problems(DetectorConfig(false_positives=4.0), slots=4) == []  # at the cap: accepted
    assert detector_problems(DetectorConfig(false_positives=4.5), slots=4)
    assert detector_problems(DetectorConfig(false_positives=1e8)) == []  # no slots given: no cap (as before)


def test_a_run_that_stops_before_its_first_clip_does_not_refuse_other_settings(monkeypatch, tiny_root,
                                                                                  tiny_saliency, tmp_path):
    out = tmp_path / "out"

    def no_memory(self, path, clip):
        raise MemoryError("no room")

    with monkeypatch.context() as patch:
        patch.setattr(features.FeatureWriter, "_write", no_memory)
        with pytest.raises(MemoryError):
            write_features(one_split(config(tiny_root, tiny_saliency, out)))
    assert json.loads((out / "features.json").read_text())["complete"] is False
    assert not list((out / "features").rglob("*.npz"))
    other = one_split(config(tiny_root, tiny_saliency, out))
    other.cells = 3  # the corrected command, with other settings: it starts afresh in the folder
    summary = write_features(other)
    assert summary["splits"]["testing"]["written"] == summary["splits"]["testing"]["clips"] > 0  # once, not twice
    saved = json.loads((out / "features.json").read_text())
    assert saved["complete"] is True and saved["settings"]["cells"] == 3


def test_a_run_that_wrote_a_clip_still_refuses_other_settings(monkeypatch, tiny_root, tiny_saliency, tmp_path):
    out = tmp_path / "out"
    write = features.FeatureWriter._write
    calls = []

    def second_fails(self, path, clip):
        calls.append(path)
        if len(calls) > 1:
            raise MemoryError("no room")
        write(self, path, clip)

    with monkeypatch.context() as patch:
        patch.setattr(features.FeatureWriter, "_write", second_fails)
        with pytest.raises(MemoryError):
            write_features(one_split(config(tiny_root, tiny_saliency, out)))
    other = one_split(config(tiny_root, tiny_saliency, out))
    other.cells = 3
    with pytest.raises(PreflightError, match="features made with other settings"):
        write_features(other)


def test_a_backbone_that_fails_to_build_leaves_no_folder(monkeypatch, tiny_root, tiny_saliency, tmp_path):
    def broken(cfg):
        raise RuntimeError("cannot build")

    monkeypatch.setattr(features, "build_model", broken)
    out = tmp_path / "out"
    with pytest.raises(RuntimeError, match="cannot build"):
        write_features(one_split(config(tiny_root, tiny_saliency, out)))
    assert not out.exists()
