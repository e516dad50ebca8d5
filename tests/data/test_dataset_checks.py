"""Dataset-level checks: empty splits, single-class evaluation splits, frame sizes, synthetic risk files, byte-order
marks, and what ``drive-data validate`` says about a folder of several datasets.

The synthetic cases damage copies of one tiny generated dataset; the frame-size cases use hand-built fixtures.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

import drive.data.validate as validation
from drive.cli.data import main as data_main
from drive.data import DatasetError, Letterbox, open_dataset
from drive.data.synthetic import generate_dataset
from drive.data.synthetic.pipeline import load_preset
from drive.data.validate import validate

from .builders import H, W, build_dad, build_dad_features, build_dada2000, build_dada_small, make_frames, write_avi

BOM = b"\xef\xbb\xbf"
DADA_ROLES = {"train": "training", "validation": "validation", "test": "testing"}
DAD_ROLES = {"train": "training", "test": "testing"}


def check_splits(*args, **kwargs) -> list[str]:
    # Looked up on call, so that each test (not the whole module) shows whether the function exists.
    return validation.check_splits(*args, **kwargs)


# ------------------------------------------------------------------------------------------------ fixtures


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    """The ``tiny`` preset in all three layouts (a few seconds); tests copy it before damaging anything."""
    out = tmp_path_factory.mktemp("tiny")
    generate_dataset(load_preset("tiny"), out)
    return out


@pytest.fixture
def copy(tiny, tmp_path):
    def copy_layout(layout: str) -> Path:
        return Path(shutil.copytree(tiny / layout, tmp_path / layout))

    return copy_layout


def list_rows(path: Path) -> list[str]:
    return path.read_text().splitlines()


def write_rows(path: Path, rows: list[str]) -> None:
    path.write_text("".join(r + "\n" for r in rows))


def resize_dada_small_video(base: Path, file_id: str, frames: int, size: tuple[int, int]) -> Path:
    """Rewrite the RGB, saliency and focus videos of ``file_id`` at ``size`` = (H, W); return the RGB path."""
    acc, vid = file_id.split("/")
    rgb = base / "rgb_videos" / acc / f"{vid}.avi"
    write_avi(rgb, make_frames(frames, size))
    for folder in ("salmap_videos", "focus_videos"):
        write_avi(base / folder / acc / f"{vid}.avi", np.full((frames, *size), 100, np.uint8))
    return rgb


# ------------------------------------------------------------------------------------------------ clean data


def test_tiny_synthetic_layouts_are_clean(tiny):
    for layout in ("dada_small", "dad", "dada2000"):
        assert validate(tiny / layout, layout) == [], layout
    assert check_splits(tiny / "dada_small", "dada_small", DADA_ROLES) == []
    assert check_splits(tiny / "dada2000", "dada2000", DADA_ROLES) == []
    assert check_splits(tiny / "dad", "dad", DAD_ROLES) == []
    assert check_splits(tiny / "dada_small", "auto", DADA_ROLES, frame_interval=5, data_aug=True) == []


# ------------------------------------------------------------------------------------------------ empty splits


def test_empty_list_file_is_an_empty_split(copy):
    root = copy("dada_small")
    list_path = root / "validation" / "validation.txt"
    list_path.write_text("")
    expected = f"{list_path}: split 'validation' holds no clips"
    assert validate(root, "dada_small") == [expected]
    assert check_splits(root, "dada_small", DADA_ROLES) == [expected]


def test_empty_dada2000_split_file(copy):
    root = copy("dada2000")
    split_file = root / "test_file.json"
    split_file.write_text("[]")
    expected = f"{split_file}: split 'testing' holds no clips"
    assert validate(root, "dada2000") == [expected]
    assert check_splits(root, "dada2000", DADA_ROLES) == [expected]


# ------------------------------------------------------------------------------------------------ one class only


def test_validation_split_with_only_positives(copy):
    root = copy("dada_small")
    list_path = root / "validation" / "validation.txt"
    write_rows(list_path, [r for r in list_rows(list_path) if r.split()[1] == "1"])  # 4/007 twice (a crop)
    expected = (f"{list_path}: split 'validation' has only positive clips (1); a validation split needs positives "
                f"and negatives")
    assert validate(root, "dada_small") == [expected]
    assert check_splits(root, "dada_small", DADA_ROLES) == [expected]
    assert check_splits(root, "dada_small", DADA_ROLES, data_aug=True) == [expected.replace("(1)", "(2)")]
    assert check_splits(root, "dada_small", DADA_ROLES, need_both_classes=()) == []


def test_a_single_class_training_split_is_no_problem(copy):
    root = copy("dada_small")
    list_path = root / "training" / "training.txt"
    write_rows(list_path, [r for r in list_rows(list_path) if r.split()[1] == "0"])
    assert validate(root, "dada_small") == []
    assert check_splits(root, "dada_small", DADA_ROLES) == []
    assert check_splits(root, "dada_small", DADA_ROLES, need_both_classes=("train",)) == [
        f"{list_path}: split 'training' has only negative clips (3); a train split needs positives and negatives"]


def test_dad_test_split_with_only_negatives(copy):
    root = copy("dad")
    (root / "videos" / "testing" / "positive" / "000005.mp4").unlink()
    folder = root / "videos" / "testing"
    expected = f"{folder}: split 'testing' has only negative clips (1); a test split needs positives and negatives"
    assert validate(root, "dad") == [expected]
    assert check_splits(root, "dad", DAD_ROLES) == [expected]


def test_dada2000_test_split_with_only_positives(copy):
    root = copy("dada2000")
    split_file = root / "test_file.json"
    entries = json.loads(split_file.read_text())
    split_file.write_text(json.dumps([e for e in entries if e[0][0] != "0"]))  # category 0 = negatives
    expected = f"{split_file}: split 'testing' has only positive clips (2); a test split needs positives and negatives"
    assert validate(root, "dada2000") == [expected]
    assert check_splits(root, "dada2000", DADA_ROLES) == [expected]


def test_dad_features_test_split_with_only_positives(tmp_path):
    root = build_dad_features(tmp_path / "dad_features")
    folder = root / "features" / "testing"
    folder.mkdir(parents=True)
    np.savez(folder / "batch_001.npz", data=np.zeros((2, 100, 3, 4), np.float32), labels=np.array([[0, 1], [0, 1]]))
    expected = f"{folder}: split 'testing' has only positive clips (2); a test split needs positives and negatives"
    assert validate(root, "dad_features") == [expected]
    assert check_splits(root, "dad_features", DAD_ROLES) == [expected]


# ------------------------------------------------------------------------------------------------ frame sizes


def test_mixed_frame_sizes_within_a_split(tmp_path):
    root = build_dada_small(tmp_path / "dada_small")
    base = root / "training"
    other = resize_dada_small_video(base, "2/002", 10, (32, 48))
    first = base / "rgb_videos" / "1" / "001.avi"
    expected = (f"{base / 'training.txt'}: clips of split 'training' differ in frame size (WxH): {first} is "
                f"{W}x{H}, {other} is 48x32")
    assert any(line.startswith(expected) for line in validate(root, "dada_small")), validate(root, "dada_small")
    problems = check_splits(root, "dada_small", {"train": "training"})
    assert len(problems) == 1 and problems[0].startswith(expected), problems
    # A transform that fixes the size makes the source sizes irrelevant.
    assert check_splits(root, "dada_small", {"train": "training"}, transform="resize", size=(24, 40)) == []
    assert check_splits(root, "dada_small", {"train": "training"}, transform=Letterbox((48, 64))) == []
    assert check_splits(root, "dada_small", {"train": "training"}, transform="none") == problems


def test_frame_sizes_differ_across_splits(tmp_path):
    root = build_dada_small(tmp_path / "dada_small")
    build_dada_small(root, phase="testing")
    for file_id, frames in (("1/001", 12), ("2/002", 10)):
        resize_dada_small_video(root / "testing", file_id, frames, (32, 48))
    assert check_splits(root, "dada_small", {"train": "training"}) == []
    assert check_splits(root, "dada_small", {"test": "testing"}) == []
    first, other = (root / phase / "rgb_videos" / "1" / "001.avi" for phase in ("training", "testing"))
    expected = (f"{root}: frame sizes differ across splits (WxH): 'training' is {W}x{H} (e.g. {first}), 'testing' "
                f"is 48x32 (e.g. {other})")
    problems = check_splits(root, "dada_small", {"train": "training", "test": "testing"})
    assert len(problems) == 1 and problems[0].startswith(expected), problems
    assert any(line.startswith(expected) for line in validate(root, "dada_small"))
    assert check_splits(root, "dada_small", {"train": "training", "test": "testing"}, transform="letterbox",
                        size=(48, 64)) == []


def test_frame_sizes_of_dad_and_dada2000_clips(tmp_path):
    dad = build_dad(tmp_path / "dad")
    odd = dad / "videos" / "training" / "negative" / "000002.mp4"
    write_avi(odd, make_frames(100, (32, 48)), 20.0, "mp4v")
    first = dad / "videos" / "training" / "positive" / "000001.mp4"
    expected = (f"{dad / 'videos' / 'training'}: clips of split 'training' differ in frame size (WxH): {first} is "
                f"{W}x{H}, {odd} is 48x32")
    assert any(line.startswith(expected) for line in validate(dad, "dad"))
    assert check_splits(dad, "dad", {"train": "training"})[0].startswith(expected)

    d2k = build_dada2000(tmp_path / "dada2000", videos={"1/001": 6, "3/014": 5, "3/015": 5},
                         accident={"1/001": 4, "3/014": 0, "3/015": 0})
    images = d2k / "3" / "015" / "images"
    for k in range(1, 6):
        cv2.imwrite(str(images / f"{k:04d}.png"), np.zeros((32, 48, 3), np.uint8))
        cv2.imwrite(str(d2k / "3" / "015" / "maps" / f"{k:04d}.png"), np.zeros((32, 48), np.uint8))
    expected = (f"{d2k / 'annotations.csv'}: clips of split 'all' differ in frame size (WxH): "
                f"{d2k / '1' / '001' / 'images'} is {W}x{H}, {images} is 48x32")
    assert any(line.startswith(expected) for line in validate(d2k, "dada2000")), validate(d2k, "dada2000")
    assert check_splits(d2k, "dada2000", {"train": "all"})[0].startswith(expected)


# ------------------------------------------------------------------------------------------------ risk files


def test_bad_risk_values_are_named_with_file_and_line(copy):
    root = copy("dada_small")
    path = root / "validation" / "risk" / "4" / "007_risk.txt"
    lines = list_rows(path)
    assert len(lines) == 33
    lines[1], lines[2], lines[4], lines[6], lines[7] = "inf", "nan", "-0.5", "soon", "-inf"
    write_rows(path, lines)
    assert validate(root, "dada_small") == [
        f"{path}:3: risk must be a number of seconds >= 0 or 'inf', got 'nan'",
        f"{path}:5: risk must be a number of seconds >= 0 or 'inf', got '-0.5'",
        f"{path}:7: expected a number of seconds or 'inf', got 'soon'",
        f"{path}:8: risk must be a number of seconds >= 0 or 'inf', got '-inf'",
    ]


def test_risk_file_shorter_or_longer_than_its_video(copy):
    root = copy("dada_small")
    short = root / "testing" / "risk" / "0" / "011_risk.txt"
    write_rows(short, list_rows(short)[:-2])
    long = root / "training" / "risk" / "3" / "001_risk.txt"
    write_rows(long, [*list_rows(long), "1.0"])
    assert sorted(validate(root, "dada_small")) == sorted([
        f"{short}: has 31 lines, fewer than the video's 33 frames (one risk value per frame)",
        f"{long}:34: has 34 lines, more than the video's 33 frames (one risk value per frame)",
    ])


def test_risk_files_of_dad_and_dada2000(copy):
    dad = copy("dad")
    path = dad / "risk" / "testing" / "negative" / "000006.txt"
    lines = list_rows(path)
    lines[9] = "NaN"
    write_rows(path, lines[:-1])
    assert validate(dad, "dad") == [
        f"{path}: has 99 lines, fewer than the video's 100 frames (one risk value per frame)",
        f"{path}:10: risk must be a number of seconds >= 0 or 'inf', got 'NaN'",
    ]
    d2k = copy("dada2000")
    path = d2k / "3" / "001" / "risk.txt"
    lines = list_rows(path)
    lines[0] = "-3"
    write_rows(path, lines)
    assert validate(d2k, "dada2000") == [f"{path}:1: risk must be a number of seconds >= 0 or 'inf', got '-3'"]


# ------------------------------------------------------------------------------------------------ byte-order marks


def test_list_file_with_a_byte_order_mark_reads_as_without(tmp_path):
    plain = build_dada_small(tmp_path / "plain")
    marked = build_dada_small(tmp_path / "marked")
    for name in ("training/training.txt", "training/coordinate/1/001_coordinate.txt"):
        (marked / name).write_bytes(BOM + (marked / name).read_bytes())
    assert validate(marked, "dada_small") == []
    assert check_splits(marked, "dada_small", {"train": "training"}) == []
    a, b = open_dataset(plain, "dada_small", data_aug=True), open_dataset(marked, "dada_small", data_aug=True)
    assert [(r.video_id, r.label, r.start, r.end, r.toa) for r in a.records] == \
           [(r.video_id, r.label, r.start, r.end, r.toa) for r in b.records]
    np.testing.assert_array_equal(a[0].fixations, b[0].fixations)


def test_dada2000_split_file_with_a_byte_order_mark(tmp_path):
    root = build_dada2000(tmp_path / "dada2000", splits={"train": ["1/001"], "test": ["1/001", "3/014"]})
    split_file = root / "test_file.json"
    split_file.write_bytes(BOM + split_file.read_bytes())
    assert validate(root, "dada2000") == []
    assert [c.video_id for c in open_dataset(root, "dada2000", "testing").records] == ["1/001", "3/014"]


def test_risk_file_with_a_byte_order_mark(copy):
    root = copy("dad")
    path = root / "risk" / "training" / "positive" / "000001.txt"
    clean = open_dataset(root, "dad", "training")[0].risk
    path.write_bytes(BOM + path.read_bytes())
    assert validate(root, "dad") == []
    np.testing.assert_array_equal(open_dataset(root, "dad", "training")[0].risk, clean)


def test_a_byte_order_mark_inside_a_list_is_named_not_shown_in_a_path(tmp_path):
    root = build_dada_small(tmp_path / "dada_small", rows=["1/001 1 0 11 8", "\ufeff2/002 0 2 9 -1"])
    list_path = root / "training" / "training.txt"
    expected = f"{list_path}:2: id '\\ufeff2/002' starts with a UTF-8 byte-order mark (U+FEFF)"
    problems = validate(root, "dada_small")
    assert len(problems) == 1 and problems[0].startswith(expected), problems
    with pytest.raises(DatasetError, match=re.escape(expected)):
        open_dataset(root, "dada_small")
    assert not any("\ufeff" in line for line in check_splits(root, "dada_small", {"train": "training"}))


# ------------------------------------------------------------------------------------------------ check_splits


def test_check_splits_turns_missing_things_into_problem_lines(tmp_path, copy):
    nowhere = tmp_path / "nowhere"
    assert check_splits(nowhere, "dada_small", DADA_ROLES) == [f"{nowhere}: dataset root is not a folder"]
    root = copy("dada_small")
    shutil.rmtree(root / "testing")
    assert check_splits(root, "dada_small", DADA_ROLES) == [f"{root / 'testing' / 'testing.txt'}: file not found"]
    problems = check_splits(root, "dada_small", {"train": "training", "test": "final"})
    assert len(problems) == 1 and problems[0].startswith(f"{root}: cannot open split 'final' (test): unknown split")
    mystery = tmp_path / "mystery"
    mystery.mkdir()
    problems = check_splits(mystery, "auto", DADA_ROLES)
    assert len(problems) == 1 and problems[0].startswith(f"{mystery}: found no known layout")
    problems = check_splits(tmp_path / "dada_small", "dad_features", {"train": "training"}, frame_interval=2)
    assert len(problems) == 1 and "no transform or frame_interval" in problems[0]


def test_check_splits_names_a_missing_video(copy):
    root = copy("dada_small")
    video = root / "testing" / "rgb_videos" / "0" / "011.avi"
    video.unlink()
    problems = check_splits(root, "dada_small", DADA_ROLES)
    assert problems == [f"{video}: video file not found"]


# ------------------------------------------------------------------------------------------------ extras


def _extras(root: Path, kind: str) -> list[Path]:
    return sorted(p for p in (root / kind).rglob("*") if p.is_file())


def test_a_lost_extra_file_is_named_by_validate_and_by_the_runs_check(copy):
    """The generator writes every synthetic extra for every clip; one boxes file gone would make the
    explanation metrics skip that clip, and the hazard oracle refuse it mid-run: both checks name it first."""
    root = copy("dad")
    boxes = _extras(root, "boxes")
    tested = [p for p in boxes if p.parts[-3] == "testing"]
    assert len(boxes) > len(tested) >= 2
    tested[0].unlink()
    expected = (f"{tested[0]}: no such file, but {len(boxes) - 1} of the {len(boxes)} clips of the dataset have "
                "their boxes file: the synthetic generator writes one for every clip (and real data has none), so "
                "a file was lost or added; `drive-synth <its preset> out=<the dataset> boxes_only=true` writes the missing "
                "boxes files, or remove every boxes file")
    assert validate(root, "dad") == [expected]
    assert check_splits(root, "dad", DAD_ROLES) == [expected.replace(
        f"{len(boxes) - 1} of the {len(boxes)} clips of the dataset",
        f"{len(tested) - 1} of the {len(tested)} clips of split 'testing'")]
    tested[1].unlink()
    problem, = validate(root, "dad")  # one line for the kind: the first missing file, and how many more
    first, other = (tested[0], tested[1]) if problem.startswith(str(tested[0])) else (tested[1], tested[0])
    assert problem.startswith(f"{first}: no such file, but {len(boxes) - 2} of the {len(boxes)} clips")
    assert f"also missing for 1 more, e.g. {other}:" in problem


def test_the_event_oracles_check_every_clips_events_file_not_only_the_first(copy):
    from drive.data import DataConfig
    from drive.runs.preflight import oracle_problems

    root = copy("dad")
    data = DataConfig(root=str(root), format="dad", synthetic_preset=None)
    assert oracle_problems(data, "testing", ["onset"]) == []
    first_clip = open_dataset(root, "dad", "testing")[0].video_id  # the clip a first-clip check reads
    last = next(p for p in sorted((root / "events" / "testing").rglob("*.txt"))
                if f"{p.parent.name}/{p.stem}" not in first_clip)
    last.unlink()
    problem, = oracle_problems(data, "testing", ["onset"])
    assert problem.startswith(f"{last}: no such file, but ") and "clips of split 'testing'" in problem


def test_extras_are_fine_for_every_clip_or_for_none(copy):
    root = copy("dada_small")
    for kind in validation.EXTRAS:  # real data: no synthetic extras at all
        shutil.rmtree(root / "training" / kind)
    assert validate(root, "dada_small") != []  # the other phases still have them: a partial set
    for phase in ("validation", "testing"):
        for kind in validation.EXTRAS:
            shutil.rmtree(root / phase / kind)
    assert validate(root, "dada_small") == []
    assert check_splits(root, "dada_small", DADA_ROLES) == []


def test_one_kind_lost_is_reported_for_that_kind_only(copy):
    root = copy("dada2000")
    lost = sorted(root.glob("*/*/events.txt"))  # dada2000 keeps a clip's extras in its own folder
    assert len(lost) >= 2
    lost[0].unlink()
    problems = validate(root, "dada2000")
    assert len(problems) == 1 and problems[0].startswith(f"{lost[0]}: no such file") and "events file" in problems[0]


# ------------------------------------------------------------------------------------------------ CLI


def test_cli_on_a_folder_of_several_datasets_names_them(tiny, capsys):
    assert data_main(["validate", str(tiny)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    layouts = ", ".join(f"{tiny / name} ({name})" for name in ("dad", "dada2000", "dada_small"))
    assert (f"error: {tiny}: holds several datasets: {layouts}; validate each, e.g. drive-data validate "
            f"{tiny / 'dad'}") in err
    assert "no known layout" not in err
    assert data_main(["summary", str(tiny)]) == 2
    assert f"e.g. drive-data summary {tiny / 'dad'}" in capsys.readouterr().err


def test_open_dataset_auto_on_a_folder_of_several_datasets_names_them(tiny):
    layouts = ", ".join(f"{tiny / name} ({name})" for name in ("dad", "dada2000", "dada_small"))
    with pytest.raises(DatasetError, match=re.escape(f"{tiny}: holds several datasets: {layouts}; open each on its "
                                                     f"own, e.g. open_dataset('{tiny / 'dad'}')")):
        open_dataset(tiny, "auto")


def test_cli_on_a_folder_of_one_nested_dataset(tmp_path, capsys):
    build_dad(tmp_path / "data" / "dad")
    root = tmp_path / "data"
    assert data_main(["validate", str(root)]) == 2
    err = capsys.readouterr().err
    assert f"error: {root}: holds a dataset in a subfolder: {root / 'dad'} (dad); validate it, e.g. drive-data " \
           f"validate {root / 'dad'}" in err


def test_cli_suggests_the_format_option_not_a_keyword(tmp_path, capsys):
    root = tmp_path / "mystery"
    root.mkdir()
    assert data_main(["validate", str(root)]) == 2
    err = capsys.readouterr().err
    assert f"error: {root}: found no known layout; pass --format, one of ['a3d_features', 'ccd', 'ccd_features', " \
           f"'dad', 'dad_features', 'dada2000', 'dada_small']" in err
    assert "format=" not in err
    both = build_dada_small(tmp_path / "both")
    (both / "annotations.csv").write_text("type,video,accident frame\n")
    assert data_main(["validate", str(both)]) == 2
    err = capsys.readouterr().err
    assert f"error: {both}: found several layouts (dada_small, dada2000); pass --format, one of" in err
    assert "format=" not in err
