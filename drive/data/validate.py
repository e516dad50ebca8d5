"""``drive-data validate``: check every list entry and file of a dataset, one line per problem; and
:func:`check_splits`, the dataset-level checks a training run makes before any compute.

Each problem reads ``path:line: what is wrong`` (or ``path: what is wrong``), the same shape as
:class:`~drive.data.DatasetError`. The validator keeps going after a problem, so one run lists them all.

Besides the per-file checks, both look at each split as a whole: it must hold clips, an evaluation split
(validation, test) must hold both classes (AUC and AP are undefined otherwise), and every clip must have one
frame size, within a split and across the splits (a batch stacks clips; training and evaluation feed one
network input size), unless a resize or letterbox transform fixes the size. The validator also checks the
synthetic extras where they exist: ``risk`` files (one value per video frame, each a number of seconds >= 0 or
``inf``), ``events`` files (every event named once with an integer frame inside the video or -1; a cue not
before its onset; a positive's onset before its accident frame, a negative without one), ``kinematics``
files (a finite float32 array of one row per video frame) and ``boxes`` files (one (road users, 6) slice per video
frame, visible boxes ordered and inside the frame, other rows zero); and that each of these kinds is there for
every clip or for none (the generator writes them all, real data has none: a partial set is a lost file).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

from . import a3d, ccd, dad, dada2000, dada_small, features
from .base import (
    VideoClipDataset,
    event_consistency,
    load_boxes,
    load_kinematics,
    parse_events,
    parse_point,
    read_lines,
)
from .errors import DatasetError
from .registry import FORMATS, detect_format, open_dataset
from .transforms import make_transform
from .video import count_frames, read_image, video_size

#: The synthetic extras, one file per clip each, that the generator writes for every clip and real data has none of.
EXTRAS = ("risk", "events", "kinematics", "boxes")

#: The role each split name of the layouts plays, for the dataset-level checks of :func:`validate`.
ROLES = {"training": "train", "validation": "validation", "testing": "test"}


class Problems(list):
    """A list of problem lines, with helpers that turn a :class:`DatasetError` into a line; ``extras`` tallies,
    per kind of synthetic extra, which clips' files are there (:func:`partial_extras` reads it)."""

    def __init__(self, *args):
        super().__init__(*args)
        self.extras: dict[str, dict[Path, bool]] = {kind: {} for kind in EXTRAS}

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


def _risk_checks(problems: Problems, path: Path, frames: int) -> None:
    """A synthetic risk file, when there is one: one value per video frame, seconds >= 0 or ``inf``."""
    if not path.is_file():
        return
    lines = problems.attempt(read_lines, path)
    if lines is None:
        return
    if len(lines) < frames:
        problems.add(path, f"has {len(lines)} lines, fewer than the video's {frames} frames (one risk value per "
                           "frame)")
    elif len(lines) > frames:
        problems.add(path, f"has {len(lines)} lines, more than the video's {frames} frames (one risk value per "
                           "frame)", frames + 1)
    for number, text in enumerate(lines, 1):
        try:
            value = float(text)
        except ValueError:
            problems.add(path, f"expected a number of seconds or 'inf', got {text!r}", number)
            continue
        if math.isnan(value) or value < 0:
            problems.add(path, f"risk must be a number of seconds >= 0 or 'inf', got {text.strip()!r}", number)


def _events_checks(problems: Problems, path: Path, frames: int, label: int, toa: int | None) -> None:
    """A synthetic events file, when there is one: its format, then its frames against the video's ``frames``
    and, for a positive video (``label`` 1), its accident frame ``toa``."""
    if not path.is_file():
        return
    lines = problems.attempt(read_lines, path)
    if lines is None:
        return
    events, found = parse_events(path, lines)
    for message, line in found + event_consistency(events, label, toa, frames):
        problems.add(path, message, line)


def _kinematics_checks(problems: Problems, path: Path, frames: int) -> None:
    """A synthetic kinematics file, when there is one: a finite (frames, KINEMATICS_WIDTH) float32 array."""
    if not path.is_file():
        return
    values = problems.attempt(load_kinematics, path)
    if values is not None and len(values) != frames:
        problems.add(path, f"has {len(values)} rows, the video {frames} frames (one row per frame)")


def _boxes_checks(problems: Problems, path: Path, frames: int, size: tuple[int, int] | None) -> None:
    """A synthetic boxes file, when there is one: (frames, road users, 6) float32, finite, ordered corners inside
    the (H, W) = ``size`` frame and known classes where visible, zero rows where not (:func:`load_boxes`)."""
    if not path.is_file():
        return
    values = problems.attempt(load_boxes, path, None, size)
    if values is not None and len(values) != frames:
        problems.add(path, f"has {len(values)} rows, the video {frames} frames (one row per frame)")


#: How to put a lost synthetic extra back, where there is a cheaper way than generating the dataset again.
_REMEDY = {"boxes": "`drive-synth <its preset> out=<the dataset> boxes_only=true` writes the missing boxes files"}


def partial_extras(extras: dict[str, dict[Path, bool]], scope: str) -> list[str]:
    """A kind of synthetic extra that some clips have and others lack: a lost or stray file, since the generator
    writes every kind for every clip and real data has none. Whatever reads that kind (the explanation metrics,
    the privileged fixation sources and baselines, the kinematics probes) would skip or refuse the clips without
    it, after compute has begun. ``extras``: kind -> {a clip's file of that kind: whether it is there};
    ``scope`` names where they were counted ("the dataset", "split 'testing'"). One line per such kind, naming
    the first missing file."""
    problems = []
    for kind, present in extras.items():
        missing = [path for path, there in present.items() if not there]
        if not missing or len(missing) == len(present):
            continue
        more = f"; also missing for {len(missing) - 1} more, e.g. {missing[1]}" if len(missing) > 1 else ""
        problems.append(str(DatasetError(missing[0], (
            f"no such file, but {len(present) - len(missing)} of the {len(present)} clips of {scope} have their "
            f"{kind} file{more}: the synthetic generator writes one for every clip (and real data has none), so "
            f"a file was lost or added; {_REMEDY.get(kind, 'regenerate the dataset')}, or remove every {kind} "
            "file"))))
    return problems


def _extras_checks(problems: Problems, paths: dict[str, Path], frames: int, label: int, toa: int | None,
                   size: tuple[int, int] | None = None) -> None:
    for kind in EXTRAS:
        problems.extras[kind][paths[kind]] = paths[kind].is_file()
    _risk_checks(problems, paths["risk"], frames)
    _events_checks(problems, paths["events"], frames, label, toa)
    _kinematics_checks(problems, paths["kinematics"], frames)
    _boxes_checks(problems, paths["boxes"], frames, size)


@dataclass
class SplitInventory:
    """What the dataset-level checks need of one split: the labels of its clips and its frame sizes."""

    name: str  # the dataset's split name, e.g. "testing"
    roles: tuple[str, ...]  # what it is used for, e.g. ("test",)
    where: str  # the list file (or folder) that defines the split
    labels: list[int] = field(default_factory=list)  # one per clip
    sizes: dict[str, tuple[int, int]] = field(default_factory=dict)  # frames file or folder -> (H, W)


def _wxh(size: tuple[int, int]) -> str:
    return f"{size[1]}x{size[0]}"


def split_checks(problems: Problems, root: Path, splits: Iterable[SplitInventory],
                 need_both_classes: Iterable[str] = ("validation", "test"), check_sizes: bool = True) -> None:
    """Dataset-level facts: empty splits, single-class splits in ``need_both_classes`` roles, and frame sizes
    that differ within a split or across the splits."""
    need_both_classes = tuple(need_both_classes)
    typical: list[tuple[str, tuple[int, int], str]] = []  # (split, its most common size, a clip of that size)
    for split in splits:
        if not split.labels:
            problems.add(split.where, f"split {split.name!r} holds no clips")
            continue
        strict = [role for role in split.roles if role in need_both_classes]
        if strict and len(set(split.labels)) == 1:
            kind = "positive" if split.labels[0] else "negative"
            problems.add(split.where, f"split {split.name!r} has only {kind} clips ({len(split.labels)}); a "
                                      f"{strict[0]} split needs positives and negatives")
        if not (check_sizes and split.sizes):
            continue
        by_size: dict[tuple[int, int], list[str]] = {}
        for clip, size in split.sizes.items():
            by_size.setdefault(tuple(size), []).append(clip)
        ranked = sorted(by_size.items(), key=lambda item: -len(item[1]))  # ties keep the order met
        if len(ranked) > 1:
            (size_a, clips_a), (size_b, clips_b) = ranked[:2]
            tally = ", ".join(f"{_wxh(size)}: {len(clips)}" for size, clips in ranked)
            problems.add(split.where, f"clips of split {split.name!r} differ in frame size (WxH): {clips_a[0]} is "
                                      f"{_wxh(size_a)}, {clips_b[0]} is {_wxh(size_b)} (videos per size: {tally}); "
                                      "a batch stacks clips of one size: resize or letterbox them")
        typical.append((split.name, ranked[0][0], ranked[0][1][0]))
    if len({size for _, size, _ in typical}) > 1:
        sizes = ", ".join(f"{name!r} is {_wxh(size)} (e.g. {clip})" for name, size, clip in typical)
        problems.add(root, f"frame sizes differ across splits (WxH): {sizes}; training and evaluation feed one "
                           "network input size: resize or letterbox them")


def validate_dada_small(root: Path) -> Problems:
    problems = Problems()
    phases = [p for p in dada_small.PHASES if (root / p).is_dir()]
    if not phases:
        problems.add(root, f"no phase folder ({', '.join(dada_small.PHASES)})")
    inventories = []
    for phase in phases:
        phase_root = root / phase
        list_path = phase_root / f"{phase}.txt"
        lines = problems.attempt(read_lines, list_path)
        seen_rows: dict[tuple, int] = {}
        need: dict[str, tuple[int, int]] = {}  # id -> (frames needed, the line needing them)
        truth: dict[str, tuple[int, int | None]] = {}  # id -> (1 if any row is positive, its accident frame)
        clips: dict[tuple[str, int], None] = {}  # the (id, label) pairs the reader keeps, in order
        for number, text in enumerate(lines or [], 1):
            if not text.strip():
                continue
            entry = problems.attempt(dada_small.parse_list_line, list_path, text, number)
            if entry is None:
                continue
            key = (entry.file_id, entry.label, entry.start, entry.end)
            if key in seen_rows:
                problems.add(list_path, f"duplicate entry {entry.file_id} (same as line {seen_rows[key]})", number)
            seen_rows.setdefault(key, number)
            clips[(entry.file_id, entry.label)] = None
            if entry.label == 1:
                truth[entry.file_id] = (1, entry.toa)
            truth.setdefault(entry.file_id, (0, None))
            frames, _ = need.get(entry.file_id, (0, number))
            if entry.end + 1 > frames:  # remember the line that needs the most frames
                need[entry.file_id] = (entry.end + 1, number)
        inventory = SplitInventory(phase, (ROLES[phase],), str(list_path), [label for _, label in clips])
        for file_id, (frames, line) in need.items():
            where = f"{list_path.name}:{line}"
            rgb = phase_root / "rgb_videos" / f"{file_id}.avi"
            checked = _video_checks(problems, rgb, frames, where)
            if checked is None:
                continue
            count, size = checked
            if size:
                inventory.sizes[str(rgb)] = size
            _map_checks(problems, phase_root / "salmap_videos" / f"{file_id}.avi", count, size)
            if (phase_root / "focus_videos").is_dir():
                _map_checks(problems, phase_root / "focus_videos" / f"{file_id}.avi", count, size)
            acc, vid = file_id.split("/")
            _coordinate_checks(problems, phase_root / "coordinate" / acc / f"{vid}_coordinate.txt", count, size)
            _extras_checks(problems, dada_small.synthetic_paths(phase_root, file_id), count, *truth[file_id], size)
        # A list that could not be read, or whose every row is broken, is reported above already.
        if lines is not None and (clips or not any(text.strip() for text in lines)):
            inventories.append(inventory)
    split_checks(problems, root, inventories)
    return problems


def validate_dada2000(root: Path) -> Problems:
    problems = Problems()
    path = root / dada2000.ANNOTATION_FILE
    parsed = problems.attempt(dada2000.annotation_rows, path)
    if parsed is None:
        return problems
    col, rows = parsed
    annotated: dict[str, tuple[int, int]] = {}  # id -> (CSV line, label)
    sizes: dict[str, tuple[Path, tuple[int, int]]] = {}  # id -> (images folder, (H, W) of its first image)
    for line, row in rows:
        result = problems.attempt(dada2000.parse_annotation_row, root, path, col, row, line)
        if result is None:
            continue
        video_id, label, toa, _ = result
        if video_id in annotated:
            problems.add(path, f"duplicate video {video_id!r} (first on line {annotated[video_id][0]})", line)
            continue
        annotated[video_id] = (line, label)
        images = problems.attempt(dada2000.list_images, root / video_id / "images")
        if images is None:
            continue
        first = problems.attempt(read_image, images[0])
        if first is not None:
            sizes[video_id] = (root / video_id / "images", first.shape[:2])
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
        _extras_checks(problems, dada2000.synthetic_paths(root, video_id), len(images), label, toa,
                       None if first is None else first.shape[:2])

    def inventory(name: str, role: str, where: Path, ids: list[str]) -> SplitInventory:
        known = [i for i in ids if i in annotated]
        return SplitInventory(name, (role,), str(where), [annotated[i][1] for i in known],
                              {str(sizes[i][0]): sizes[i][1] for i in known if i in sizes})

    inventories = []
    for split, name in dada2000.SPLIT_FILES.items():
        if (root / name).is_file():
            ids = problems.attempt(dada2000.read_split, root, split)
            for video_id in ids or []:
                if video_id not in annotated:
                    problems.add(root / name, f"video {video_id!r} is not in {dada2000.ANNOTATION_FILE}")
            if ids is not None:
                inventories.append(inventory(split, ROLES[split], root / name, ids))
    if not inventories and not any((root / name).is_file() for name in dada2000.SPLIT_FILES.values()):
        inventories.append(inventory("all", "all", path, list(annotated)))  # no split files: one split of all
    split_checks(problems, root, inventories)
    return problems


def validate_dad(root: Path, num_frames: int = dad.NUM_FRAMES) -> Problems:
    problems = Problems()
    splits = [s for s in dad.SPLITS if (root / "videos" / s).is_dir()]
    if not splits:
        problems.add(root / "videos", "no split folder (training, testing)")
    inventories = []
    for split in splits:
        videos = problems.attempt(dad.list_videos, root, split)
        if videos is None:
            continue
        inventory = SplitInventory(split, (ROLES[split],), str(root / "videos" / split), [label for _, label in videos])
        labels_by_name: dict[str, Path] = {}
        for path, _ in videos:
            if path.stem in labels_by_name:
                problems.add(path, f"duplicate clip name (also {labels_by_name[path.stem]})")
            labels_by_name.setdefault(path.stem, path)
            checked = _video_checks(problems, path, num_frames, "a DAD clip")
            if checked is None:
                continue
            if checked[0] > num_frames:
                problems.add(path, f"has {checked[0]} frames; DAD clips have {num_frames}")
            if checked[1]:
                inventory.sizes[str(path)] = checked[1]
            label = int(path.parent.name == "positive")
            _extras_checks(problems, dad.synthetic_paths(path), checked[0], label, dad.TOA if label else None,
                           checked[1])
        inventories.append(inventory)
    split_checks(problems, root, inventories)
    return problems


def feature_clip_problems(dataset, lengths: list[int] | None = None) -> tuple[list[str], tuple | None]:
    """Every clip of a feature split read once (what training reads anyway): each file that does not read, has
    no frames, non-finite values or detections out of order (the readers check these) or features of another
    (slots, dim) than the split's first is a problem naming it. Returns (problems, the split's (slots, dim)); with
    ``lengths`` (a list) the steps of every clip read are appended to it."""
    problems, shape = [], None
    for i in range(len(dataset)):
        try:
            clip = dataset[i]
        except DatasetError as err:
            problems.append(str(err))
            continue
        if lengths is not None:
            lengths.append(len(clip.features))
        here = tuple(clip.features.shape[1:])
        if shape is None:
            shape = here
        elif here != shape:
            where = clip.meta.get("path", clip.video_id) if isinstance(clip.meta, dict) else clip.video_id
            problems.append(f"{where}: features of (slots, dim) {here}, but the split's first clip has {shape}")
    return problems, shape


def validate_dad_features(root: Path) -> Problems:
    problems = Problems()
    # DAD's own two splits, and the validation split drive-features writes when the source data has one
    splits = [s for s in (*dad.SPLITS, "validation") if any((root / f / s).is_dir() for f in dad.FEATURE_FOLDERS)]
    if not splits:
        problems.add(root, f"no feature folder ({' or '.join(dad.FEATURE_FOLDERS)}/<split>)")
    inventories = []
    for split in splits:
        dataset = problems.attempt(dad.DadFeatureDataset, root, split)
        if dataset is None:
            continue
        inventories.append(SplitInventory(split, (ROLES[split],), str(dataset.files[0].parent),
                                          [label for *_, label in dataset.index]))
        for line in feature_clip_problems(dataset)[0]:
            problems.append(line)
    split_checks(problems, root, inventories, check_sizes=False)
    return problems


def _feature_list(problems: Problems, path: Path) -> list[features.FeatureEntry]:
    """The good lines of a feature list; each bad or repeated line is a problem at ``path:line``."""
    lines = problems.attempt(read_lines, path)
    entries: list[features.FeatureEntry] = []
    seen: dict[str, int] = {}
    for number, text in enumerate(lines or [], 1):
        entry = problems.attempt(features.parse_feature_line, path, text, number)
        if entry is None:
            continue
        if entry.relpath in seen:
            problems.add(path, f"{entry.relpath} listed twice (first on line {seen[entry.relpath]})", number)
            continue
        seen[entry.relpath] = number
        entries.append(entry)
    if lines is not None and not entries and not any(text.strip() for text in lines):
        problems.add(path, "the list holds no clips")
    return entries


def _crash_annotations(problems: Problems, root: Path) -> dict[str, ccd.CrashAnnotation] | None:
    """CCD's ``videos/Crash-1500.txt`` by video name, each bad line a problem; None when the file is absent."""
    path = root / "videos" / ccd.ANNOTATION
    if not path.is_file():
        return None
    found: dict[str, ccd.CrashAnnotation] = {}
    for number, text in enumerate(problems.attempt(read_lines, path) or [], 1):
        if not text.strip():
            continue
        annotation = problems.attempt(ccd.parse_crash_line, path, text, number)
        if annotation is None:
            continue
        if annotation.name in found:
            problems.add(path, f"video {annotation.name} annotated twice (first on line {found[annotation.name].line})",
                         number)
            continue
        found[annotation.name] = annotation
    return found


def _feature_splits(root: Path) -> list[str]:
    return [split for split in features.SPLIT_LISTS if features.list_path(root, split).is_file()]


def validate_ccd_features(root: Path) -> Problems:
    problems = Problems()
    splits = _feature_splits(root)
    if not splits:
        problems.add(root / features.FEATURE_FOLDER, "no split list (train.txt, test.txt)")
    annotations = _crash_annotations(problems, root)
    if annotations is None and splits:
        problems.add(root / "videos" / ccd.ANNOTATION, "not found: the positives' accident frames come from it")
    inventories = []
    for split in splits:
        path = features.list_path(root, split)
        inventory = SplitInventory(split, (ROLES[split],), str(path))
        for entry in _feature_list(problems, path):
            inventory.labels.append(entry.label)
            file = root / features.FEATURE_FOLDER / entry.relpath
            if not file.is_file():
                problems.add(path, f"{entry.relpath}: feature file not found ({file})", entry.line)
                continue
            arrays = problems.attempt(features.load_members, file, ("data", "labels"), ("det",))
            if arrays is None:
                continue
            stored = problems.attempt(features.one_hot_label, file, arrays["labels"])
            if stored is not None and stored != entry.label:
                problems.add(path, f"{entry.relpath} is listed with label {entry.label} but its one-hot labels say "
                                   f"{stored}", entry.line)
            data = problems.attempt(features.check_features, file, arrays["data"], ccd.NUM_FRAMES, "data")
            if data is not None and "det" in arrays:
                problems.attempt(features.check_detections, file, arrays["det"], data)
            name = Path(entry.relpath).stem
            if entry.label and annotations is not None and name not in annotations:
                problems.add(path, f"positive {entry.relpath} has no line in {root / 'videos' / ccd.ANNOTATION} (its "
                                   "accident frame)", entry.line)
        inventories.append(inventory)
    split_checks(problems, root, inventories, check_sizes=False)
    return problems


def validate_a3d_features(root: Path) -> Problems:
    problems = Problems()
    splits = _feature_splits(root)
    if not splits:
        problems.add(root / features.FEATURE_FOLDER, "no split list (train.txt, test.txt)")
    inventories = []
    for split in splits:
        path = features.list_path(root, split)
        inventory = SplitInventory(split, (ROLES[split],), str(path))
        for entry in _feature_list(problems, path):
            inventory.labels.append(entry.label)
            folder = entry.relpath.split("/")[0]
            if folder in a3d.FOLDERS.values() and folder != a3d.FOLDERS[entry.label]:
                problems.add(path, f"{entry.relpath} is labelled {entry.label} but lies under {folder}/", entry.line)
            file = root / features.FEATURE_FOLDER / entry.relpath
            pickle_file = root / "detections" / f"{entry.clip_id}.pkl"
            data = None
            if not file.is_file():
                problems.add(path, f"{entry.relpath}: feature file not found ({file})", entry.line)
            else:
                arrays = problems.attempt(features.load_members, file, ("features",))
                if arrays is not None:
                    data = problems.attempt(features.check_features, file, arrays["features"], a3d.NUM_FRAMES,
                                            "features")
            if not pickle_file.is_file():
                problems.add(path, f"{entry.relpath}: detection file not found ({pickle_file})", entry.line)
            else:
                detections = problems.attempt(a3d.load_array_pickle, pickle_file)
                if detections is not None and data is not None:
                    problems.attempt(features.check_detections, pickle_file, detections, data)
            if entry.label:
                labels = root / "frame_labels" / f"{Path(entry.relpath).stem}.txt"
                if not labels.is_file():
                    problems.add(path, f"{entry.relpath}: frame labels not found ({labels})", entry.line)
                else:
                    problems.attempt(a3d.parse_frame_labels, labels, a3d.NUM_FRAMES)
        inventories.append(inventory)
    split_checks(problems, root, inventories, check_sizes=False)
    return problems


def validate_ccd(root: Path, num_frames: int = ccd.NUM_FRAMES) -> Problems:
    problems = Problems()
    videos = {label: sorted((root / "videos" / folder).glob("*.mp4")) for label, folder in ccd.VIDEO_FOLDERS.items()}
    if not any(videos.values()):
        problems.add(root / "videos", f"no .mp4 videos under {' or '.join(ccd.VIDEO_FOLDERS.values())}/")
    annotations = _crash_annotations(problems, root)
    annotation_path = root / "videos" / ccd.ANNOTATION
    if annotations is None and videos[1]:
        problems.add(annotation_path, "not found: the accident videos' accident frames come from it")
    sizes: dict[str, tuple[int, int]] = {}
    for label, paths in videos.items():
        for path in paths:
            checked = _video_checks(problems, path, num_frames, "a CCD clip")
            if checked is None:
                continue
            if checked[0] > num_frames:
                problems.add(path, f"has {checked[0]} frames; CCD clips have {num_frames}")
            if checked[1]:
                sizes[str(path)] = checked[1]
            toa = None
            if label and annotations is not None:
                if path.stem not in annotations:
                    problems.add(annotation_path, f"no line for the accident video {path}")
                    continue
                toa = annotations[path.stem].toa
            _extras_checks(problems, ccd.synthetic_paths(path), checked[0], label, toa, checked[1])
    for name, annotation in (annotations or {}).items():
        if not (root / "videos" / ccd.VIDEO_FOLDERS[1] / f"{name}.mp4").is_file():
            problems.add(annotation_path, f"video {name} has no file {ccd.VIDEO_FOLDERS[1]}/{name}.mp4",
                         annotation.line)
    inventories = []
    if ccd.has_split_lists(root):
        for split in _feature_splits(root):
            path = features.list_path(root, split)
            inventory = SplitInventory(split, (ROLES[split],), str(path))
            for entry in _feature_list(problems, path):
                video = root / "videos" / ccd.VIDEO_FOLDERS[entry.label] / f"{Path(entry.relpath).stem}.mp4"
                if not video.is_file():
                    problems.add(path, f"{entry.relpath}: video not found ({video})", entry.line)
                    continue
                inventory.labels.append(entry.label)
                if str(video) in sizes:
                    inventory.sizes[str(video)] = sizes[str(video)]
            inventories.append(inventory)
    else:
        for split in features.SPLIT_LISTS:
            dataset = problems.attempt(ccd.CcdDataset, root, split, 1, None, None, 0 if annotations is None else None)
            if dataset is not None:
                inventories.append(SplitInventory(
                    split, (ROLES[split],), dataset.source, [r.label for r in dataset.records],
                    {r.meta["path"]: sizes[r.meta["path"]] for r in dataset.records if r.meta["path"] in sizes}))
    split_checks(problems, root, inventories)
    return problems


VALIDATORS = {
    "dada_small": validate_dada_small,
    "dada2000": validate_dada2000,
    "dad": validate_dad,
    "dad_features": validate_dad_features,
    "ccd": validate_ccd,
    "ccd_features": validate_ccd_features,
    "a3d_features": validate_a3d_features,
}


def validate(root: str | Path, format: str) -> list[str]:
    """All problems of the dataset at ``root`` in ``format``, per file and then per split (over every split the
    layout has); an empty list means it is clean."""
    if format not in VALIDATORS:
        raise ValueError(f"unknown format {format!r}; expected one of {sorted(VALIDATORS)}")
    root = Path(root)
    if not root.is_dir():
        return [str(DatasetError(root, "dataset root is not a folder"))]
    problems = VALIDATORS[format](root)
    return [*problems, *partial_extras(problems.extras, "the dataset")]


def _split_source(dataset, fmt: str, root: Path, split: str) -> str:
    """The list file (or folder) that defines a split, to name in its problems."""
    if fmt == "dada_small":
        return str(dataset.phase_root / f"{dataset.phase_root.name}.txt")
    if fmt == "dada2000":
        name = dada2000.SPLIT_ALIASES.get(split, split)
        return str(root / dada2000.SPLIT_FILES.get(name, dada2000.ANNOTATION_FILE))  # "all": the annotations
    if fmt == "dad":
        return str(root / "videos" / dad.split_name(split))
    return dataset.source


def extras_of(dataset: VideoClipDataset) -> dict[str, dict[Path, bool]]:
    """Per kind of synthetic extra, each clip's file of that kind and whether it is there (records sharing a
    video share its files; a reader without such files lists none)."""
    extras: dict[str, dict[Path, bool]] = {kind: {} for kind in EXTRAS}
    for kind in EXTRAS:
        where = getattr(dataset, f"{kind}_path")
        for record in dataset.records:
            path = where(record)
            if path is not None and path not in extras[kind]:
                extras[kind][path] = path.is_file()
    return extras


def check_splits(root, fmt, splits: dict[str, str], *, need_both_classes=("validation", "test"),
                 frame_interval: int = 1, **reader_options) -> list[str]:
    """Check the splits a run will use before it spends any compute; return every problem as one line.

    Args:
        root: the dataset root; fmt: its format, or ``"auto"`` to detect it.
        splits: role -> split name of the dataset, e.g. ``{"train": "training", "validation": "validation",
            "test": "testing"}``; two roles may share a split.
        need_both_classes: the roles whose split must hold positives and negatives (AUC and AP need both).
        frame_interval, reader_options: what the run passes to :func:`~drive.data.open_dataset` (``transform``,
            ``size``, ``data_aug``, ...), so each split is opened as the run will open it.

    Checked: each split opens and holds clips; the ``need_both_classes`` splits hold both labels; and, unless
    ``transform`` fixes the frame size (resize or letterbox), one source frame size across the clips of each
    split and across all the splits (a batch stacks clips; training and evaluation feed one network input
    size); and each kind of synthetic extra present for every clip of a split or for none
    (:func:`partial_extras`). Sizes are read from one frame per video; no clip is decoded.

    Never raises on a data problem: a missing root, list file or video, an unknown split, a layout that cannot
    be detected, each becomes a line ``path[:line]: what is wrong``. An empty list means the splits are usable.
    """
    problems = Problems()
    root = Path(root)
    if not root.is_dir():
        problems.add(root, "dataset root is not a folder")
        return list(problems)
    if fmt == "auto":
        fmt = problems.attempt(detect_format, root)
        if fmt is None:
            return list(problems)
    if fmt not in FORMATS:
        problems.add(root, f"unknown format {fmt!r}; expected one of {sorted(FORMATS)}")
        return list(problems)
    transform = reader_options.pop("transform", None)
    size = reader_options.pop("size", None)
    if isinstance(transform, str):
        try:
            transform = make_transform(transform, size)
        except ValueError as err:
            problems.add(root, f"cannot open the splits: {err}")
            return list(problems)
    roles: dict[str, list[str]] = {}  # split name -> its roles, in the order given
    for role, name in splits.items():
        roles.setdefault(name, []).append(role)
    inventories = []
    for name, its_roles in roles.items():
        try:
            dataset = open_dataset(root, fmt, name, frame_interval=frame_interval, transform=transform,
                                   **reader_options)
        except DatasetError as err:
            problems.append(str(err))
            continue
        except (ValueError, OSError) as err:  # an unknown split name, an option the format rejects, a file system
            problems.add(root, f"cannot open split {name!r} ({', '.join(its_roles)}): {err}")
            continue
        inventory = SplitInventory(name, tuple(its_roles), _split_source(dataset, fmt, root, name))
        if isinstance(dataset, VideoClipDataset):
            inventory.labels = [record.label for record in dataset.records]
            problems += partial_extras(extras_of(dataset), f"split {name!r}")
            if transform is None:
                for record in dataset.records:
                    clip = dataset.frames_path(record)
                    if clip not in inventory.sizes:
                        try:
                            found = problems.attempt(dataset.source_size, record)
                        except OSError as err:
                            problems.add(clip, f"cannot read: {err}")
                            continue
                        if found is not None:
                            inventory.sizes[clip] = tuple(found)
        else:  # precomputed features: no frames
            inventory.labels = dataset.labels
        inventories.append(inventory)
    split_checks(problems, root, inventories, need_both_classes, check_sizes=transform is None)
    return list(problems)
