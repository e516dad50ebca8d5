"""``drive-data validate``: check every list entry and file of a dataset, one line per problem.

Each problem reads ``path:line: what is wrong`` (or ``path: what is wrong``), the same shape as
:class:`~drive.data.DatasetError`. The validator keeps going after a problem, so one run lists them all.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from . import dad, dada2000, dada_small
from .base import parse_point, read_lines
from .errors import DatasetError
from .video import count_frames, video_size


class Problems(list):
    """A list of problem lines, with helpers that turn a :class:`DatasetError` into a line."""

    def add(self, path, message: str, line: int | None = None) -> None:
        self.append(str(DatasetError(path, message, line)))

    def attempt(self, fn: Callable, *args):
        """Call ``fn``; on a :class:`DatasetError` record it and return None."""
        try:
            return fn(*args)
        except DatasetError as err:
            self.append(str(err))
            return None


def _video_checks(problems: Problems, path: Path, need: int, where: str) -> tuple[int, tuple] | None:
    """Frame count and size of a video that must have at least ``need`` frames."""
    frames = problems.attempt(count_frames, path)
    if frames is None:
        return None
    if frames < need:
        problems.add(path, f"has {frames} frames, fewer than the {need} that {where} needs")
    size = problems.attempt(video_size, path) if frames else None
    return frames, size


def _coordinate_checks(problems: Problems, path: Path, frames: int, size: tuple[int, int] | None) -> None:
    lines = problems.attempt(read_lines, path)
    if lines is None:
        return
    if len(lines) < frames:
        problems.add(path, f"has {len(lines)} lines, shorter than the video's {frames} frames")
    for number, text in enumerate(lines, 1):
        point = problems.attempt(parse_point, path, text, number)
        if point and size and (point[0] > size[1] or point[1] > size[0]):
            problems.add(path, f"fixation {point} lies outside the {size[1]}x{size[0]} frame", number)


def _map_checks(problems: Problems, path: Path, frames: int, size: tuple | None) -> None:
    checked = _video_checks(problems, path, frames, "its RGB video")
    if checked and size and checked[1] and checked[1] != size:
        problems.add(path, f"frames are {checked[1][1]}x{checked[1][0]}, the RGB video's are {size[1]}x{size[0]}")
    if checked and checked[0] > frames:
        problems.add(path, f"has {checked[0]} frames, the RGB video {frames}")


def validate_dada_small(root: Path) -> Problems:
    problems = Problems()
    phases = [p for p in dada_small.PHASES if (root / p).is_dir()]
    if not phases:
        problems.add(root, f"no phase folder ({', '.join(dada_small.PHASES)})")
    for phase in phases:
        phase_root = root / phase
        list_path = phase_root / f"{phase}.txt"
        lines = problems.attempt(read_lines, list_path) or []
        seen_rows: dict[tuple, int] = {}
        need: dict[str, tuple[int, int]] = {}  # id -> (frames needed, the line needing them)
        for number, text in enumerate(lines, 1):
            if not text.strip():
                continue
            entry = problems.attempt(dada_small.parse_list_line, list_path, text, number)
            if entry is None:
                continue
            key = (entry.file_id, entry.label, entry.start, entry.end)
            if key in seen_rows:
                problems.add(list_path, f"duplicate entry {entry.file_id} (same as line {seen_rows[key]})", number)
            seen_rows.setdefault(key, number)
            frames, _ = need.get(entry.file_id, (0, number))
            if entry.end + 1 > frames:  # remember the line that needs the most frames
                need[entry.file_id] = (entry.end + 1, number)
        for file_id, (frames, line) in need.items():
            where = f"{list_path.name}:{line}"
            rgb = phase_root / "rgb_videos" / f"{file_id}.avi"
            checked = _video_checks(problems, rgb, frames, where)
            if checked is None:
                continue
            count, size = checked
            _map_checks(problems, phase_root / "salmap_videos" / f"{file_id}.avi", count, size)
            if (phase_root / "focus_videos").is_dir():
                _map_checks(problems, phase_root / "focus_videos" / f"{file_id}.avi", count, size)
            acc, vid = file_id.split("/")
            _coordinate_checks(problems, phase_root / "coordinate" / acc / f"{vid}_coordinate.txt", count, size)
    return problems


def validate_dada2000(root: Path) -> Problems:
    problems = Problems()
    path = root / dada2000.ANNOTATION_FILE
    parsed = problems.attempt(dada2000.annotation_rows, path)
    if parsed is None:
        return problems
    col, rows = parsed
    annotated: dict[str, int] = {}
    for line, row in rows:
        result = problems.attempt(dada2000.parse_annotation_row, root, path, col, row, line)
        if result is None:
            continue
        video_id, _, toa, _ = result
        if video_id in annotated:
            problems.add(path, f"duplicate video {video_id!r} (first on line {annotated[video_id]})", line)
            continue
        annotated[video_id] = line
        images = problems.attempt(dada2000.list_images, root / video_id / "images")
        if images is None:
            continue
        if toa is not None and toa >= len(images):
            problems.add(path, f"accident frame {toa + 1} beyond the {len(images)} images of {video_id}", line)
        maps_folder = root / video_id / "maps"
        if maps_folder.is_dir():
            maps = problems.attempt(dada2000.list_images, maps_folder)
            if maps is not None and len(maps) != len(images):
                problems.add(maps_folder, f"has {len(maps)} maps for {len(images)} images")
        fixations = root / video_id / "fixations.txt"
        if fixations.is_file():
            _coordinate_checks(problems, fixations, len(images), None)
    for split, name in dada2000.SPLIT_FILES.items():
        if (root / name).is_file():
            ids = problems.attempt(dada2000.read_split, root, split) or []
            for video_id in ids:
                if video_id not in annotated:
                    problems.add(root / name, f"video {video_id!r} is not in {dada2000.ANNOTATION_FILE}")
    return problems


def validate_dad(root: Path, num_frames: int = dad.NUM_FRAMES) -> Problems:
    problems = Problems()
    splits = [s for s in dad.SPLITS if (root / "videos" / s).is_dir()]
    if not splits:
        problems.add(root / "videos", "no split folder (training, testing)")
    for split in splits:
        videos = problems.attempt(dad.list_videos, root, split) or []
        labels_by_name: dict[str, Path] = {}
        for path, _ in videos:
            if path.stem in labels_by_name:
                problems.add(path, f"duplicate clip name (also {labels_by_name[path.stem]})")
            labels_by_name.setdefault(path.stem, path)
            checked = _video_checks(problems, path, num_frames, "a DAD clip")
            if checked and checked[0] > num_frames:
                problems.add(path, f"has {checked[0]} frames; DAD clips have {num_frames}")
    return problems


def validate_dad_features(root: Path) -> Problems:
    problems = Problems()
    splits = [s for s in dad.SPLITS if any((root / f / s).is_dir() for f in dad.FEATURE_FOLDERS)]
    if not splits:
        problems.add(root, f"no feature folder ({' or '.join(dad.FEATURE_FOLDERS)}/<split>)")
    for split in splits:
        dataset = problems.attempt(dad.DadFeatureDataset, root, split)
        if dataset is None:
            continue
        for i in range(len(dataset)):
            item = problems.attempt(dataset.__getitem__, i)
            if item is not None and item.detections is not None and len(item.detections) != len(item.features):
                problems.add(item.meta["path"], f"det has {len(item.detections)} frames, data "
                                                f"{len(item.features)}")
            if item is not None and not np.isfinite(item.features).all():
                problems.add(item.meta["path"], "data holds NaN or inf values")
    return problems


VALIDATORS = {
    "dada_small": validate_dada_small,
    "dada2000": validate_dada2000,
    "dad": validate_dad,
    "dad_features": validate_dad_features,
}


def validate(root: str | Path, format: str) -> list[str]:
    """All problems of the dataset at ``root`` in ``format``; an empty list means it is clean."""
    if format not in VALIDATORS:
        raise ValueError(f"unknown format {format!r}; expected one of {sorted(VALIDATORS)}")
    root = Path(root)
    if not root.is_dir():
        return [str(DatasetError(root, "dataset root is not a folder"))]
    return list(VALIDATORS[format](root))
