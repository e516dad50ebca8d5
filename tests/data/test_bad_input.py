"""Bad input: every broken dataset file gives its own :class:`DatasetError` from the readers (naming the file, and
the 1-based line where there is one) and its own ``path:line: message`` line from the validator.

Each case builds a clean hand-made fixture (``builders.py``) under ``tmp_path`` and breaks exactly one thing.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from drive.cli.data import main as data_main
from drive.data import DatasetError, open_dataset
from drive.data.validate import validate

from .builders import (
    H,
    W,
    build_dad,
    build_dad_features,
    build_dada2000,
    build_dada_small,
    make_frames,
    write_avi,
)

# ------------------------------------------------------------------------------------------------ helpers


def at(path: Path, line: int | None = None) -> str:
    """Regex for the ``path:line: `` (or ``path: ``) prefix shared by DatasetError and validator lines."""
    return re.escape(str(path) if line is None else f"{path}:{line}") + ": "


def split_of(fmt: str) -> str:
    return "all" if fmt == "dada2000" else "training"


def read_clip(root: Path, fmt: str, index: int = 0, **options):
    """Open the dataset and decode one clip: where a reader must raise, it raises in here."""
    return open_dataset(root, fmt, split=split_of(fmt), **options)[index]


def assert_problem(problems: list[str], pattern: str) -> None:
    """``pattern`` (anchored at the start, so it must begin with the path) matches one validator line."""
    assert any(re.match(pattern, line) for line in problems), f"no line matches {pattern!r} in {problems}"


def check_both(root: Path, fmt: str, reader: str, validator: str, index: int = 0) -> None:
    with pytest.raises(DatasetError, match=reader):
        read_clip(root, fmt, index)
    assert_problem(validate(root, fmt), validator)


def small(tmp_path: Path, **kwargs) -> tuple[Path, Path]:
    """A dada_small root and its training phase folder (1/001: 12 frames, 2/002: 10 frames)."""
    root = build_dada_small(tmp_path / "dada_small", **kwargs)
    return root, root / "training"


def rewrite_line(path: Path, line: int, text: str) -> None:
    lines = path.read_text().splitlines()
    lines[line - 1] = text
    path.write_text("\n".join(lines) + "\n")


def drop_last_line(path: Path) -> None:
    path.write_text("\n".join(path.read_text().splitlines()[:-1]) + "\n")


def gray_maps(n: int, size=(H, W)) -> np.ndarray:
    return np.full((n, *size), 100, np.uint8)


BUILDERS = {
    "dada_small": build_dada_small,
    "dada2000": build_dada2000,
    "dad": build_dad,
    "dad_features": build_dad_features,
}


# ------------------------------------------------------------------------------------------------ clean fixtures


@pytest.mark.parametrize("fmt", sorted(BUILDERS))
def test_clean_fixture_validates_and_reads(tmp_path, fmt):
    root = BUILDERS[fmt](tmp_path / fmt)
    assert validate(root, fmt) == []
    dataset = open_dataset(root, fmt, split=split_of(fmt))
    assert len(dataset) == 2
    assert [dataset[i].label for i in range(2)] == [1, 0]


# ------------------------------------------------------------------------------------------------ dada_small list rows

LIST_ROW_CASES = {
    "toa_after_end": ("1/001 1 0 11 12", r"toa 12 outside \[start, end\] = \[0, 11\]"),
    "toa_before_start": ("1/001 1 3 11 2", r"toa 2 outside \[start, end\] = \[3, 11\]"),
    "positive_toa_minus_one": ("1/001 1 0 11 -1", r"toa -1 outside \[start, end\] = \[0, 11\]"),
    "negative_toa_not_minus_one": ("2/002 0 2 9 5", r"a negative \(label 0\) must have toa -1, got 5"),
    "four_fields": ("1/001 1 0 11", r"expected 5 fields 'acc/vid label start end toa', got 4"),
    "six_fields": ("1/001 1 0 11 8 9", r"expected 5 fields 'acc/vid label start end toa', got 6"),
    "word_field": ("1/001 1 0 eleven 8",
                   r"label, start, end and toa must be integers, got \['1', '0', 'eleven', '8'\]"),
    "float_field": ("1/001 1 0 11 8.5", r"label, start, end and toa must be integers"),
    "label_2": ("1/001 2 0 11 8", r"label must be 0 or 1, got 2"),
    "label_minus_1": ("1/001 -1 0 11 8", r"label must be 0 or 1, got -1"),
    "negative_start": ("1/001 1 -1 11 8", r"need 0 <= start <= end, got start=-1 end=11"),
    "end_before_start": ("1/001 1 9 5 8", r"need 0 <= start <= end, got start=9 end=5"),
    "id_without_category": ("001 1 0 11 8", r"id '001' must read '<acc>/<vid>'"),
    # ids that escape the root
    "dotdot_two_levels": ("../x/001 1 0 11 8", r"id '\.\./x/001' is empty, absolute or escapes the dataset root"),
    "dotdot_one_level": ("../001 1 0 11 8", r"id '\.\./001' is empty, absolute or escapes the dataset root"),
    "dotdot_inside": ("1/../../001 1 0 11 8", r"id '1/\.\./\.\./001' is empty, absolute or escapes"),
    "absolute": ("/x/001 1 0 11 8", r"id '/x/001' is empty, absolute or escapes the dataset root"),
    "backslash": ("1\\001 1 0 11 8", r"id '1\\\\001' is empty, absolute or escapes the dataset root"),
}


@pytest.mark.parametrize(("row", "message"), LIST_ROW_CASES.values(), ids=LIST_ROW_CASES.keys())
def test_dada_small_bad_list_row(tmp_path, row, message):
    root, base = small(tmp_path, rows=["1/001 1 0 11 8", row, "2/002 0 2 9 -1"])
    list_path = base / "training.txt"
    check_both(root, "dada_small", at(list_path, 2) + message, at(list_path, 2) + message)


def test_dada_small_blank_lines_keep_line_numbers(tmp_path):
    root, base = small(tmp_path, rows=["1/001 1 0 11 8", "", "   ", "1/001 1 0 11 99"])
    message = r"toa 99 outside \[start, end\] = \[0, 11\]"
    check_both(root, "dada_small", at(base / "training.txt", 4) + message, at(base / "training.txt", 4) + message)


def test_dada_small_identical_row_repeated(tmp_path):
    root, base = small(tmp_path, rows=["1/001 1 0 11 8", "2/002 0 2 9 -1", "1/001 1 0 11 8"])
    list_path = base / "training.txt"
    assert validate(root, "dada_small") == [f"{list_path}:3: duplicate entry 1/001 (same as line 1)"]
    # The reader keeps DRIVE's de-duplication: the first row of each (id, label), the repeat only with data_aug.
    assert [r.source for r in open_dataset(root, "dada_small").records] == [f"{list_path}:1", f"{list_path}:2"]
    assert len(open_dataset(root, "dada_small", data_aug=True)) == 3


# ------------------------------------------------------------------------------------------------ dada_small files
# Each case breaks one file of clip 0 (list line 1: "1/001 1 0 11 8", a 12-frame video) and returns
# (reader regex, validator regex).


UNOPENABLE = r"cannot open video \(unreadable or unsupported codec\)"


def broken_video(name: str, folder: str, content: bytes | None) -> Callable[[Path], tuple[str, str]]:
    """A case that deletes clip 0's video in ``folder`` (``content`` None) or overwrites it with ``content``."""

    def breaker(base: Path):
        path = base / folder / "1" / "001.avi"
        if content is None:
            path.unlink()
            return at(path) + "video file not found", at(path) + "video file not found"
        path.write_bytes(content)
        return at(path) + UNOPENABLE, at(path) + UNOPENABLE

    breaker.__name__ = name
    return breaker


BROKEN_VIDEOS = [
    broken_video("missing_rgb", "rgb_videos", None),
    broken_video("garbage_rgb", "rgb_videos", b"\x00garbage, not a video\xff" * 64),
    broken_video("empty_rgb", "rgb_videos", b""),
    broken_video("missing_salmap", "salmap_videos", None),
    broken_video("garbage_salmap", "salmap_videos", b"RIFF....AVI garbage" * 32),
]


def short_rgb(base: Path):
    path = base / "rgb_videos" / "1" / "001.avi"
    write_avi(path, make_frames(8))
    return (at(path) + "video has 8 frames, but frame 8 was asked for",
            at(path) + r"has 8 frames, fewer than the 12 that training\.txt:1 needs")


def salmap_other_size(base: Path):
    path = base / "salmap_videos" / "1" / "001.avi"
    write_avi(path, gray_maps(12, size=(32, 48)))
    return (at(path) + f"saliency frames are 48x32, the video's are {W}x{H}",
            at(path) + f"frames are 48x32, the RGB video's are {W}x{H}")


def salmap_shorter(base: Path):
    path = base / "salmap_videos" / "1" / "001.avi"
    write_avi(path, gray_maps(8))
    return (at(path) + "video has 8 frames, but frame 8 was asked for",
            at(path) + "has 8 frames, fewer than the 12 that its RGB video needs")


def coordinates_short(base: Path):
    path = base / "coordinate" / "1" / "001_coordinate.txt"
    drop_last_line(path)
    return (at(path) + "has 11 lines but frame 11 needs line 12",
            at(path) + "has 11 lines, shorter than the video's 12 frames")


def bad_coordinate_line(name: str, line: int, text: str, complaint: str) -> Callable[[Path], tuple[str, str]]:
    """A case that rewrites one line of a coordinate file; reader and validator give the same message."""

    def breaker(base: Path):
        path = base / "coordinate" / "1" / "001_coordinate.txt"
        rewrite_line(path, line, text)
        message = at(path, line) + complaint
        return message, message

    breaker.__name__ = name
    return breaker


MALFORMED_COORDINATES = [
    bad_coordinate_line("coordinates_semicolon", 6, "12;7", r"expected 'x,y', got '12;7'"),
    bad_coordinate_line("coordinates_words", 6, "a,b", r"expected two numbers 'x,y', got 'a,b'"),
    bad_coordinate_line("coordinates_three_numbers", 12, "1,2,3", r"expected 'x,y', got '1,2,3'"),
    bad_coordinate_line("coordinates_negative", 1, "-3,4", r"coordinates must be finite and >= 0, got '-3,4'"),
    bad_coordinate_line("coordinates_nan", 2, "nan,4", r"coordinates must be finite and >= 0, got 'nan,4'"),
]


def coordinates_outside_frame(base: Path):
    path = base / "coordinate" / "1" / "001_coordinate.txt"
    rewrite_line(path, 6, f"{W + 59},5")
    return (at(path, 6) + rf"fixation \({W + 59}, 5\) lies outside the {W}x{H} frame",
            at(path, 6) + rf"fixation \({W + 59}\.0, 5\.0\) lies outside the {W}x{H} frame")


def coordinates_missing(base: Path):
    path = base / "coordinate" / "1" / "001_coordinate.txt"
    path.unlink()
    return at(path) + "file not found", at(path) + "file not found"


def coordinates_not_text(base: Path):
    path = base / "coordinate" / "1" / "001_coordinate.txt"
    path.write_bytes(b"\xff\xfe\x00\x81" * 10)
    return at(path) + "cannot read: ", at(path) + "cannot read: "


DADA_SMALL_FILE_CASES: list[Callable[[Path], tuple[str, str]]] = [
    *BROKEN_VIDEOS, short_rgb, salmap_other_size, salmap_shorter,
    coordinates_short, *MALFORMED_COORDINATES, coordinates_outside_frame, coordinates_missing, coordinates_not_text,
]


@pytest.mark.parametrize("breaker", DADA_SMALL_FILE_CASES, ids=lambda f: f.__name__)
def test_dada_small_bad_file(tmp_path, breaker):
    root, base = small(tmp_path)
    reader, validator = breaker(base)
    check_both(root, "dada_small", reader, validator)


def test_dada_small_unreadable_list_file(tmp_path):
    root, base = small(tmp_path)
    (base / "training.txt").write_bytes(b"1/001 1 0 11 8\n\xff\xfe\n")
    message = at(base / "training.txt") + "cannot read: "
    check_both(root, "dada_small", message, message)


def test_dada_small_short_video_names_the_line_that_needs_the_frames(tmp_path):
    root, base = small(tmp_path, videos={"1/001": 8}, rows=["1/001 1 0 5 3", "1/001 1 2 11 8"])
    rgb = base / "rgb_videos" / "1" / "001.avi"
    with pytest.raises(DatasetError, match=at(rgb) + "video has 8 frames, but frame 8 was asked for"):
        read_clip(root, "dada_small", 1, data_aug=True)
    assert_problem(validate(root, "dada_small"),
                   at(rgb) + r"has 8 frames, fewer than the 12 that training\.txt:2 needs")


# ------------------------------------------------------------------------------------------------ dada2000
# Default fixture: 1/001 (6 images, accident at image 4, CSV line 2) and 3/014 (5 images, CSV line 3).

CSV_HEADER = "type,video,whether an accident occurred (1/0),accident frame\n"


def dada2000(tmp_path: Path, **kwargs) -> Path:
    return build_dada2000(tmp_path / "dada2000", **kwargs)


def test_dada2000_accident_frame_beyond_images(tmp_path):
    root = dada2000(tmp_path, accident={"1/001": 7, "3/014": 0})
    message = at(root / "annotations.csv", 2) + "accident frame 7 beyond the 6 images of 1/001"
    check_both(root, "dada2000", message, message)


def test_dada2000_accident_on_last_image_is_fine(tmp_path):
    root = dada2000(tmp_path, accident={"1/001": 6, "3/014": 0})
    assert validate(root, "dada2000") == []
    assert read_clip(root, "dada2000").toa == 5


def test_dada2000_image_numbering_gap(tmp_path):
    root = dada2000(tmp_path, videos={"1/001": 3, "3/014": 5}, accident={"1/001": 2, "3/014": 0})
    images = root / "1" / "001" / "images"
    (images / "0003.png").rename(images / "0004.png")  # 0001, 0002, 0004
    message = at(images / "0004.png") + r"frame numbering must run 0001\.\.0003 without gaps; expected frame 0003 here"
    check_both(root, "dada2000", message, message)


def test_dada2000_map_numbering_gap(tmp_path):
    root = dada2000(tmp_path)
    maps = root / "1" / "001" / "maps"
    (maps / "0002.png").unlink()
    message = at(maps / "0003.png") + r"frame numbering must run 0001\.\.0005 without gaps; expected frame 0002 here"
    check_both(root, "dada2000", message, message)


def test_dada2000_fewer_maps_than_images(tmp_path):
    root = dada2000(tmp_path)
    maps = root / "1" / "001" / "maps"
    (maps / "0006.png").unlink()
    check_both(root, "dada2000", at(maps) + "has 5 frames, frame 6 is needed", at(maps) + "has 5 maps for 6 images")


def test_dada2000_missing_images(tmp_path):
    root = dada2000(tmp_path)
    images = root / "1" / "001" / "images"
    for path in images.iterdir():
        path.unlink()
    check_both(root, "dada2000", at(images) + r"no \.png/\.jpg frames", at(images) + r"no \.png/\.jpg frames")


def test_dada2000_fixations_shorter_than_images(tmp_path):
    root = dada2000(tmp_path)
    path = root / "1" / "001" / "fixations.txt"
    drop_last_line(path)
    check_both(root, "dada2000", at(path) + "has 5 lines but frame 5 needs line 6",
               at(path) + "has 5 lines, shorter than the video's 6 frames")


@pytest.mark.parametrize(("text", "message"), [("12;7", r"expected 'x,y', got '12;7'"),
                                               ("a,b", r"expected two numbers 'x,y', got 'a,b'")])
def test_dada2000_malformed_fixation_line(tmp_path, text, message):
    root = dada2000(tmp_path)
    path = root / "1" / "001" / "fixations.txt"
    rewrite_line(path, 3, text)
    check_both(root, "dada2000", at(path, 3) + message, at(path, 3) + message)


@pytest.mark.parametrize("spelling", ["1", "001"])
def test_dada2000_duplicate_video_row(tmp_path, spelling):
    root = dada2000(tmp_path)
    csv_path = root / "annotations.csv"
    csv_path.write_text(csv_path.read_text() + f"1,{spelling},1,4\n")
    message = at(csv_path, 4) + r"duplicate video '1/001' \(first on line 2\)"
    check_both(root, "dada2000", message, message)


ANNOTATION_ROW_CASES = {
    "type_dotdot": ("..,1,1,4", r"id '\.\./001' is empty, absolute or escapes the dataset root"),
    "type_absolute": ("/tmp,1,1,4", r"id '/tmp/001' is empty, absolute or escapes the dataset root"),
    "type_empty": (",1,1,4", r"id '/001' is empty, absolute or escapes the dataset root"),
    "video_dotdot": ("1,..,1,4", r"id '1/\.\.' is empty, absolute or escapes the dataset root"),
    "too_few_columns": ("1,1,1", r"expected 4 columns, got 3"),
    "label_not_integer": ("1,1,yes,4", r"accident frame and label must be integers"),
    "frame_not_integer": ("1,1,1,four", r"accident frame and label must be integers"),
    "label_2": ("1,1,2,4", r"label must be 0 or 1, got 2"),
    "positive_without_frame": ("1,1,1,0", r"a positive needs an accident frame >= 1 \(1-based image number\)"),
}


@pytest.mark.parametrize(("row", "message"), ANNOTATION_ROW_CASES.values(), ids=ANNOTATION_ROW_CASES.keys())
def test_dada2000_bad_annotation_row(tmp_path, row, message):
    root = dada2000(tmp_path)
    csv_path = root / "annotations.csv"
    csv_path.write_text(CSV_HEADER + "3,14,0,0\n" + row + "\n")
    check_both(root, "dada2000", at(csv_path, 3) + message, at(csv_path, 3) + message)


def test_dada2000_header_without_column(tmp_path):
    root = dada2000(tmp_path)
    csv_path = root / "annotations.csv"
    csv_path.write_text("type,video,frame\n1,1,4\n")
    message = at(csv_path, 1) + r"header lacks the column 'accident frame'"
    check_both(root, "dada2000", message, message)


def test_dada2000_line_numbers_after_multiline_cell(tmp_path):
    root = dada2000(tmp_path)
    csv_path = root / "annotations.csv"
    csv_path.write_text('type,video,accident frame,note\n1,1,4,"rear-end,\nat night"\n3,14,99,none\n')
    message = at(csv_path, 4) + "accident frame 99 beyond the 5 images of 3/014"
    check_both(root, "dada2000", message, message)


def test_dada2000_annotations_not_utf8(tmp_path):
    root = dada2000(tmp_path)
    csv_path = root / "annotations.csv"
    csv_path.write_bytes((CSV_HEADER + "1,1,1,4\n3,14,0,0 caf\xe9\n").encode("latin-1"))
    check_both(root, "dada2000", at(csv_path) + "cannot read", at(csv_path) + "cannot read")


def test_dada2000_annotations_with_a_byte_order_mark_are_read(tmp_path):
    """Not bad input: spreadsheet "CSV UTF-8" exports start with a BOM, which must not hide the first column."""
    root = dada2000(tmp_path)
    csv_path = root / "annotations.csv"
    csv_path.write_bytes(b"\xef\xbb\xbf" + csv_path.read_bytes())
    assert validate(root, "dada2000") == []
    assert [c.toa for c in open_dataset(root, "dada2000", "all")] == [3, None]


# ------------------------------------------------------------------------------------------------ dad videos


def test_dad_video_shorter_than_100_frames(tmp_path):
    root = build_dad(tmp_path / "dad", frames=60)
    path = root / "videos" / "training" / "positive" / "000001.mp4"
    check_both(root, "dad", at(path) + "video has 60 frames, but frame 60 was asked for",
               at(path) + "has 60 frames, fewer than the 100 that a DAD clip needs")


def test_dad_garbage_video(tmp_path):
    root = build_dad(tmp_path / "dad")
    path = root / "videos" / "training" / "negative" / "000002.mp4"
    path.write_bytes(b"\x00\x00\x00\x18ftypjunk" * 40)
    message = at(path) + r"cannot open video \(unreadable or unsupported codec\)"
    check_both(root, "dad", message, message, index=1)


def test_dad_same_name_positive_and_negative(tmp_path):
    root = build_dad(tmp_path / "dad", positives=("000001",), negatives=("000001",))
    videos = root / "videos" / "training"
    assert validate(root, "dad") == [
        f"{videos / 'negative' / '000001.mp4'}: duplicate clip name (also {videos / 'positive' / '000001.mp4'})"
    ]


# ------------------------------------------------------------------------------------------------ dad features


def features(tmp_path: Path, **arrays) -> tuple[Path, Path]:
    """A dad_features root with one batch file holding exactly ``arrays``."""
    root = tmp_path / "dad_features"
    path = root / "features" / "training" / "batch_001.npz"
    path.parent.mkdir(parents=True)
    np.savez(path, **arrays)
    return root, path


def clip_data(clips: int = 2, frames: int = 100) -> np.ndarray:
    return np.zeros((clips, frames, 3, 4), np.float32)


@pytest.mark.parametrize("labels", [[[1, 1], [1, 0]], [[0, 2], [1, 0]], [[0.5, 0.5], [1, 0]], [[0, 1, 0], [1, 0, 0]]],
                         ids=["both_ones", "two", "halves", "three_classes"])
def test_dad_features_labels_not_one_hot(tmp_path, labels):
    root, path = features(tmp_path, data=clip_data(), labels=np.array(labels))
    message = at(path) + re.escape(f"labels must be one-hot of length 2, got {np.array(labels)[0].tolist()}")
    check_both(root, "dad_features", message, message)


def test_dad_features_per_clip_label_not_one_hot(tmp_path):
    root = build_dad_features(tmp_path / "dad_features", per_clip=True)
    path = root / "vgg16_features" / "training" / "b001_neg.npz"
    np.savez(path, data=clip_data(1)[0], labels=np.array([0, 0]))
    message = at(path) + r"labels must be one-hot of length 2, got \[0, 0\]"
    check_both(root, "dad_features", message, message)


def test_dad_features_missing_data(tmp_path):
    root, path = features(tmp_path, labels=np.array([[0, 1], [1, 0]]))
    message = at(path) + r"missing arrays \['data'\]"
    check_both(root, "dad_features", message, message)


def test_dad_features_data_not_per_clip(tmp_path):
    root, path = features(tmp_path, data=np.zeros((2, 100, 12), np.float32), labels=np.array([[0, 1], [1, 0]]))
    message = at(path) + r"data must be \(T, N, D\) per clip, got \(100, 12\)"
    check_both(root, "dad_features", message, message)


def test_dad_features_positive_shorter_than_toa(tmp_path):
    root, path = features(tmp_path, data=clip_data(frames=50), labels=np.array([[0, 1], [1, 0]]))
    message = at(path) + r"clip has 50 frames, fewer than toa 90 \+ 1"
    check_both(root, "dad_features", message, message)


def test_dad_features_garbage_file(tmp_path):
    root = tmp_path / "dad_features"
    path = root / "features" / "training" / "batch_001.npz"
    path.parent.mkdir(parents=True)
    path.write_bytes(b"not an npz archive" * 8)
    check_both(root, "dad_features", at(path) + "unreadable feature file: ", at(path) + "unreadable feature file: ")


def test_dad_features_missing_labels(tmp_path):
    root, path = features(tmp_path, data=clip_data())
    expected = f"{path}: missing array 'labels' (has ['data'])"
    with pytest.raises(DatasetError) as err:
        read_clip(root, "dad_features")
    assert str(err.value) == expected
    assert validate(root, "dad_features") == [expected]


def test_dad_features_fewer_data_rows_than_labels(tmp_path):
    root, path = features(tmp_path, data=clip_data(1), labels=np.array([[0, 1], [1, 0]]))
    message = at(path) + r".*data.*1.*labels.*2"
    check_both(root, "dad_features", message, message, index=1)


# ------------------------------------------------------------------------------------------------ indexing


@pytest.mark.parametrize("fmt", sorted(BUILDERS))
def test_index_past_the_end_raises_and_minus_one_is_the_last_clip(tmp_path, fmt):
    dataset = open_dataset(BUILDERS[fmt](tmp_path / fmt), fmt, split=split_of(fmt))
    n = len(dataset)
    with pytest.raises(IndexError):
        dataset[n]
    with pytest.raises(IndexError):
        dataset[-n - 1]
    last, also_last = dataset[-1], dataset[n - 1]
    assert last.video_id == also_last.video_id != dataset[0].video_id
    assert last.meta == also_last.meta


def test_coordinate_file_one_line_short_raises_instead_of_wrapping(tmp_path):
    root, base = small(tmp_path, videos={"1/001": 12}, rows=["1/001 1 0 11 8"], missing=())
    dataset = open_dataset(root, "dada_small")
    clip = dataset[-1]
    # Frame k pairs with line k + 1 ("k+1,2k+1"): frame 0 is not wrapped onto the last line.
    assert clip.fixations[0].tolist() == [1.0, 1.0] and clip.fixations[-1].tolist() == [12.0, 23.0]
    path = base / "coordinate" / "1" / "001_coordinate.txt"
    drop_last_line(path)
    for index in (0, -1):
        with pytest.raises(DatasetError, match=at(path) + "has 11 lines but frame 11 needs line 12"):
            dataset[index]


# ------------------------------------------------------------------------------------------------ layout detection


def no_layout_cases():
    def empty(root: Path):
        root.mkdir()

    def unrelated_files(root: Path):
        root.mkdir()
        (root / "notes.txt").write_text("hello\n")
        (root / "clips").mkdir()

    def phase_folder_without_list(root: Path):
        (root / "training" / "rgb_videos").mkdir(parents=True)

    return [empty, unrelated_files, phase_folder_without_list]


@pytest.mark.parametrize("make", no_layout_cases(), ids=lambda f: f.__name__)
def test_auto_on_folder_with_no_known_layout(tmp_path, make):
    root = tmp_path / "mystery"
    make(root)
    with pytest.raises(DatasetError, match=at(root) + r"found no known layout; pass format= one of \["):
        open_dataset(root, "auto")


def test_auto_on_missing_folder(tmp_path):
    root = tmp_path / "nowhere"
    with pytest.raises(DatasetError, match=at(root) + "dataset root is not a folder"):
        open_dataset(root, "auto")
    assert validate(root, "dada_small") == [f"{root}: dataset root is not a folder"]


def test_auto_on_folder_with_two_layouts(tmp_path):
    root = build_dada_small(tmp_path / "both")
    (root / "annotations.csv").write_text(CSV_HEADER)
    with pytest.raises(DatasetError, match=at(root) + r"found several layouts \(dada_small, dada2000\)"):
        open_dataset(root, "auto")


# ------------------------------------------------------------------------------------------------ CLI


def test_cli_validate_prints_one_line_per_problem(tmp_path, capsys):
    root, base = small(tmp_path, rows=["1/001 1 0 11 8", "2/002 0 2 9 3", "1/001 1 0 11 8"])
    coordinates = base / "coordinate" / "2" / "002_coordinate.txt"
    rewrite_line(coordinates, 5, "a,b")
    assert data_main(["validate", str(root), "--format", "dada_small"]) == 1
    out, err = capsys.readouterr()
    list_path = base / "training.txt"
    assert out.splitlines() == [
        f"{list_path}:2: a negative (label 0) must have toa -1, got 3",
        f"{list_path}:3: duplicate entry 1/001 (same as line 1)",
    ]
    assert "2 problem(s) in the dada_small layout" in err
    # The coordinate file of 2/002 is only checked once a valid row names it.
    rewrite_line(list_path, 2, "2/002 0 2 9 -1")
    assert data_main(["validate", str(root), "--format", "dada_small"]) == 1
    assert f"{coordinates}:5: expected two numbers 'x,y', got 'a,b'" in capsys.readouterr().out.splitlines()


@pytest.mark.parametrize("fmt", ["dada_small", "auto"])
def test_cli_validate_clean_fixture(tmp_path, capsys, fmt):
    root, _ = small(tmp_path)
    assert data_main(["validate", str(root), "--format", fmt]) == 0
    out, err = capsys.readouterr()
    assert out == ""
    assert "0 problem(s) in the dada_small layout" in err


def test_cli_validate_auto_on_unknown_layout(tmp_path, capsys):
    root = tmp_path / "mystery"
    root.mkdir()
    assert data_main(["validate", str(root)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert re.search(rf"^error: {at(root)}found no known layout", err, re.MULTILINE)
