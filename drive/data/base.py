"""What every video reader shares: a list of clip records, lazy decoding per clip, transforms, the Clip."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from torch.utils.data import Dataset

from ..fileio import ARRAY_FILE_ERRORS
from .clip import Clip
from .errors import DatasetError
from .transforms import Letterbox, LetterboxGeometry, Resize, Transform, map_boxes
from .video import read_frames, video_size


@dataclass(frozen=True)
class ClipRecord:
    """One clip as a list file (or a folder walk) describes it, before anything is decoded.

    Frame numbers are 0-based indices into the source video; ``end`` is inclusive.
    """

    video_id: str
    label: int
    start: int
    end: int
    toa: int | None  # source frame index of the accident, None for negatives
    source: str  # "path:line" (or path) of the entry, for error messages
    meta: dict[str, Any] = field(default_factory=dict, compare=False)

    def sampled_indices(self, interval: int) -> np.ndarray:
        return np.arange(self.start, self.end + 1, interval, dtype=np.int64)

    def sampled_toa(self, interval: int) -> int | None:
        """Index into the sampled frames of the last sampled frame at or before the accident frame."""
        return None if self.toa is None else (self.toa - self.start) // interval

    def sampled_event(self, frame: int, interval: int) -> int | None:
        """Index into the sampled frames of the first sampled frame at or after source frame ``frame`` (the
        first step whose frame shows the event under way); 0 for an event before ``start``, None for none
        (``frame`` < 0) or one after the last sampled frame."""
        if frame < 0:
            return None
        step = max(0, -((self.start - frame) // interval))  # ceil((frame - start) / interval)
        return step if self.start + step * interval <= self.end else None


def parse_point_lines(path: Path, lines: list[str], rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Parse the ``x,y`` lines at 0-based ``rows`` of a coordinate file.

    Returns (T, 2) float32 points and a (T,) mask that is True where x > 0 and y > 0 (DADA's ``0,0`` means
    "no fixation"). Line numbers in errors are 1-based, as editors show them.
    """
    if len(rows) and rows[-1] >= len(lines):
        raise DatasetError(path, f"has {len(lines)} lines but frame {int(rows[-1])} needs line {int(rows[-1]) + 1}")
    points = np.zeros((len(rows), 2), dtype=np.float32)
    for i, row in enumerate(rows):
        points[i] = parse_point(path, lines[row], int(row) + 1)
    mask = (points[:, 0] > 0) & (points[:, 1] > 0)
    points[~mask] = 0.0
    return points, mask


def parse_point(path: Path | str, text: str, line: int) -> tuple[float, float]:
    parts = text.strip().split(",")
    if len(parts) != 2:
        raise DatasetError(path, f"expected 'x,y', got {text.strip()!r}", line)
    try:
        x, y = float(parts[0]), float(parts[1])
    except ValueError:
        raise DatasetError(path, f"expected two numbers 'x,y', got {text.strip()!r}", line) from None
    if not (np.isfinite(x) and np.isfinite(y)) or x < 0 or y < 0:
        raise DatasetError(path, f"coordinates must be finite and >= 0, got {text.strip()!r}", line)
    return x, y


BYTE_ORDER_MARK = "\ufeff"

# Synthetic extras beside the risk files (data/README.md, "Synthetic datasets").
#: The lines of an events file, in this order: "<name> <source frame>" (0-based, -1 = none).
EVENT_NAMES = ("onset", "cue", "near_miss_onset", "near_miss_cue")
#: Road users per frame in a kinematics file, and the columns each one fills.
KINEMATIC_USERS = 4
KINEMATIC_USER_COLUMNS = ("present", "x", "z", "vx", "vz", "ttc", "on_course", "visible")
#: Every column of a kinematics row: the ego's speed, then the users ranked nearest to a collision first.
KINEMATICS_COLUMNS = ("ego_speed", *(f"user{j}_{name}" for j in range(KINEMATIC_USERS)
                                     for name in KINEMATIC_USER_COLUMNS))
KINEMATICS_WIDTH = len(KINEMATICS_COLUMNS)
#: The columns of a boxes file, per frame and road user: the box in pixels, a score (1 visible, 0 not) and a class.
BOX_COLUMNS = ("x1", "y1", "x2", "y2", "score", "class")
BOX_WIDTH = len(BOX_COLUMNS)
#: Class ids of the boxes files' last column (0 only in the all-zero rows of road users not visible).
BOX_CLASSES = {1: "car", 2: "truck", 3: "pedestrian"}


def format_events(events: dict[str, int | None]) -> str:
    """The text of an events file: one ``<name> <source frame>`` line per name of ``EVENT_NAMES``, in that
    order, -1 where the event is None (or missing)."""
    return "".join(f"{name} {-1 if events.get(name) is None else int(events[name])}\n" for name in EVENT_NAMES)


def parse_events(path: Path | str, lines: list[str]) -> tuple[dict[str, tuple[int, int]], list[tuple[str, int | None]]]:
    """An events file's ``name -> (source frame, line)`` and its format problems as (message, line or None):
    a line that is not ``<name> <integer>``, an unknown or repeated name, a frame below -1, a missing name."""
    events: dict[str, tuple[int, int]] = {}
    problems: list[tuple[str, int | None]] = []
    for number, text in enumerate(lines, 1):
        if not text.strip():
            continue
        fields = text.split()
        if len(fields) != 2:
            problems.append((f"expected '<name> <frame>', got {text.strip()!r}", number))
            continue
        name, value = fields
        if name not in EVENT_NAMES:
            problems.append((f"unknown event {name!r}; expected one of {', '.join(EVENT_NAMES)}", number))
            continue
        if name in events:
            problems.append((f"event {name!r} given twice (first on line {events[name][1]})", number))
            continue
        try:
            frame = int(value)
        except ValueError:
            problems.append((f"the frame of {name!r} must be an integer (-1 for none), got {value!r}", number))
            continue
        if frame < -1:
            problems.append((f"the frame of {name!r} must be a 0-based frame index or -1 for none, got {frame}",
                             number))
            continue
        events[name] = (frame, number)
    missing = [name for name in EVENT_NAMES if name not in events]
    if missing and not problems:
        problems.append((f"missing event(s) {', '.join(missing)} (every file names {', '.join(EVENT_NAMES)})",
                         None))
    return events, problems


def event_consistency(events: dict[str, tuple[int, int]], label: int | None, toa: int | None,
                      frames: int | None = None) -> list[tuple[str, int | None]]:
    """What contradicts the video in a parsed events file: a frame beyond the video's ``frames``, a cue before
    its onset or without one, a positive video (``label`` 1) whose onset is not before its accident frame
    ``toa``, a negative video (``label`` 0) with a hazard onset. ``label`` None skips the last two."""
    problems: list[tuple[str, int | None]] = []
    for name, (frame, line) in events.items():
        if frames is not None and frame >= frames:
            problems.append((f"{name} frame {frame} beyond the video's {frames} frames", line))
    for onset, cue in (("onset", "cue"), ("near_miss_onset", "near_miss_cue")):
        if onset in events and cue in events:
            (start, _), (seen, line) = events[onset], events[cue]
            if seen >= 0 and start < 0:
                problems.append((f"{cue} {seen} but {onset} is -1 (no cue without an onset)", line))
            elif seen >= 0 and seen < start:
                problems.append((f"{cue} {seen} comes before {onset} {start}", line))
    if "onset" in events:
        onset, line = events["onset"]
        if label == 1 and toa is not None and not 0 <= onset < toa:
            problems.append((f"a positive's onset must be a frame before its accident frame {toa}, got {onset}",
                             line))
        if label == 0 and onset != -1:
            problems.append((f"a negative has no hazard: its onset must be -1, got {onset}", line))
    return problems


def read_lines(path: Path) -> list[str]:
    """The lines of a UTF-8 text file; a leading byte-order mark (some editors write one) is dropped."""
    if not path.is_file():
        raise DatasetError(path, "file not found")
    try:
        return path.read_text(encoding="utf-8-sig").splitlines()
    except (OSError, UnicodeDecodeError) as err:
        raise DatasetError(path, f"cannot read: {err}") from None


def safe_join(root: Path, relative: str, where: str, line: int | None = None) -> Path:
    """``root / relative``, refusing absolute paths and paths that escape ``root`` (``../``).

    A byte-order mark inside an id (a second file pasted into a list, a spreadsheet cell) is named as such
    rather than left to show up, invisible, in a "file not found" path.
    """
    if BYTE_ORDER_MARK in relative:
        where_in = "starts with" if relative.startswith(BYTE_ORDER_MARK) else "holds"
        raise DatasetError(where, f"id {relative!r} {where_in} a UTF-8 byte-order mark (U+FEFF); save the file "
                                  "as UTF-8 without one", line)
    if not relative or Path(relative).is_absolute() or ".." in Path(relative).parts or "\\" in relative:
        raise DatasetError(where, f"id {relative!r} is empty, absolute or escapes the dataset root", line)
    return root / relative


class VideoClipDataset(Dataset, ABC):
    """A sized, indexable dataset of :class:`Clip`, decoding one clip per ``__getitem__``.

    Subclasses provide the records and three readers (frames, saliency, fixations) for one record. The
    dataset holds only the records, so it pickles cheaply into ``DataLoader`` workers.
    """

    format: str = ""

    def __init__(
        self,
        records: list[ClipRecord],
        frame_interval: int = 1,
        transform: Transform | None = None,
        saliency_size: tuple[int, int] | None = None,
    ):
        if frame_interval < 1:
            raise ValueError(f"frame_interval must be >= 1, got {frame_interval}")
        self.records = records
        self.frame_interval = frame_interval
        self.transform = transform
        self.saliency_size = tuple(saliency_size) if saliency_size else None

    def __len__(self) -> int:
        return len(self.records)

    def __getitem__(self, index: int) -> Clip:
        if not -len(self) <= index < len(self):
            raise IndexError(f"clip index {index} out of range for {len(self)} clips")
        record = self.records[index]
        indices = record.sampled_indices(self.frame_interval)
        try:
            frames, source_fps = self.read_frames(record, indices)
            source_size = frames.shape[1:3]
            saliency = self.read_saliency(record, indices, source_size)
            fixations, mask = self.read_fixations(record, indices, source_size)
            risk = self.read_risk(record, indices)
            extras = {**self.read_events(record), **self.read_kinematics(record, indices)}
            boxes = self.read_boxes(record, indices, source_size)
        except DatasetError as err:
            if record.source.split(":")[0] == err.path:
                raise
            # Name the entry that asked for the file too: the fix may belong in either place.
            raise DatasetError(err.path, f"{err.message} (clip {record.video_id} of {record.source})",
                               err.line) from None
        content_box = (0, 0, *source_size)  # (top, left, rows, cols) of the picture inside the frame
        if isinstance(self.transform, Letterbox):
            geometry = LetterboxGeometry.of(source_size, self.transform.size)
            content_box = (*geometry.offset, *geometry.content_size)
        elif self.transform is not None:
            content_box = (0, 0, *self.transform.size)
        if self.transform is not None:
            frames = self.transform.frames(frames)
            if saliency is not None:
                saliency = self.transform.maps(saliency, self.saliency_size)
            fixations = self.transform.points(fixations, source_size)
            fixations[~mask] = 0.0
            if boxes is not None:
                shown = boxes[..., 4] > 0
                boxes = map_boxes(self.transform, boxes, source_size)
                boxes[~shown] = 0.0
        if boxes is not None:
            extras["boxes"] = boxes
        if saliency is not None and self.saliency_size and saliency.shape[1:] != self.saliency_size:
            saliency = Resize(self.saliency_size).maps(saliency)
        return Clip(
            video_id=record.video_id,
            frames=frames,
            fps=source_fps / self.frame_interval,
            label=record.label,
            toa=record.sampled_toa(self.frame_interval),
            fixations=fixations.astype(np.float32),
            fixation_mask=mask,
            saliency=None if saliency is None else np.clip(saliency, 0.0, 1.0).astype(np.float32),
            frame_indices=indices,
            source_fps=source_fps,
            risk=risk,
            meta={"source": record.source, "start": record.start, "end": record.end, "content_box": content_box,
                  **record.meta, **extras},
        )

    # Subclasses implement these three for one record.
    @abstractmethod
    def read_frames(self, record: ClipRecord, indices: np.ndarray) -> tuple[np.ndarray, float]:
        """(T, H, W, 3) uint8 RGB source frames and the source fps."""

    def read_saliency(self, record: ClipRecord, indices: np.ndarray, size: tuple[int, int]) -> np.ndarray | None:
        """(T, H, W) float32 maps in [0, 1] at the source frame size, or None."""
        return None

    def read_fixations(
        self, record: ClipRecord, indices: np.ndarray, size: tuple[int, int]
    ) -> tuple[np.ndarray, np.ndarray]:
        """(T, 2) float32 (x, y) source pixels and a (T,) bool mask; no fixations by default."""
        return np.zeros((len(indices), 2), np.float32), np.zeros(len(indices), bool)

    def frames_path(self, record: ClipRecord) -> str:
        """The file or folder holding the record's frames, to name the clip in messages."""
        return record.source

    def source_size(self, record: ClipRecord) -> tuple[int, int]:
        """(H, W) of the record's source frames, before any transform. Readers override this to read one
        frame's size without decoding the clip; this fallback decodes the clip's first frame."""
        return tuple(self.read_frames(record, np.array([record.start]))[0].shape[1:3])

    def risk_path(self, record: ClipRecord) -> Path | None:
        """Where a synthetic dataset keeps the record's ground-truth risk (one value per video frame)."""
        return None

    def read_risk(self, record: ClipRecord, indices: np.ndarray) -> np.ndarray | None:
        """(T,) float32 time to collision in seconds (``inf`` = none) when the dataset has a risk file."""
        path = self.risk_path(record)
        if path is None or not path.is_file():
            return None
        lines = read_lines(path)
        if indices[-1] >= len(lines):
            raise DatasetError(path, f"has {len(lines)} lines but frame {int(indices[-1])} needs line "
                                     f"{int(indices[-1]) + 1}")
        values = np.empty(len(indices), np.float32)
        for i, row in enumerate(indices):
            try:
                values[i] = float(lines[row])
            except ValueError:
                raise DatasetError(path, f"expected a number of seconds or 'inf', got {lines[row]!r}",
                                   int(row) + 1) from None
        return values


    def events_path(self, record: ClipRecord) -> Path | None:
        """Where a synthetic dataset keeps the video's events file (onset and cue frames)."""
        return None

    def kinematics_path(self, record: ClipRecord) -> Path | None:
        """Where a synthetic dataset keeps the video's kinematics (one row per video frame)."""
        return None

    def boxes_path(self, record: ClipRecord) -> Path | None:
        """Where a synthetic dataset keeps the video's ground-truth boxes (one (U, 6) slice per video frame)."""
        return None

    def read_boxes(self, record: ClipRecord, indices: np.ndarray, size: tuple[int, int]) -> np.ndarray | None:
        """(T, U, ``BOX_WIDTH``) float32 ground-truth boxes of the sampled frames in pixels of the (H, W) = ``size``
        source frames, when the dataset has a boxes file (see :func:`load_boxes`); None otherwise."""
        path = self.boxes_path(record)
        if path is None or not path.is_file():
            return None
        return load_boxes(path, int(indices[-1]) + 1, size)[indices]

    def read_events(self, record: ClipRecord) -> dict:
        """``onset``, ``cue``, ``near_miss_onset``, ``near_miss_cue`` as step indices (int or None) and
        ``event_frames`` (source frames, -1 for none) when the dataset has an events file; {} otherwise.

        A step is the first sampled frame at or after the event (:meth:`ClipRecord.sampled_event`). A
        negative clip (label 0) has no hazard: its ``onset`` and ``cue`` are None whatever the file says.
        """
        path = self.events_path(record)
        if path is None or not path.is_file():
            return {}
        events, problems = parse_events(path, read_lines(path))
        if not problems:  # a negative row may be cut from a positive video: only a positive's events are checked
            problems = event_consistency(events, 1 if record.label == 1 else None, record.toa)
        if problems:
            message, line = problems[0]
            raise DatasetError(path, message, line)
        meta: dict = {"event_frames": {name: frame for name, (frame, _) in events.items()}}
        for name, (frame, _) in events.items():
            hazard = name in ("onset", "cue")
            meta[name] = None if hazard and record.label == 0 else record.sampled_event(frame, self.frame_interval)
        return meta

    def read_kinematics(self, record: ClipRecord, indices: np.ndarray) -> dict:
        """``{"kinematics": (T, F) float32}``, the rows of the sampled frames, when the dataset has a
        kinematics file; {} otherwise."""
        path = self.kinematics_path(record)
        if path is None or not path.is_file():
            return {}
        return {"kinematics": load_kinematics(path, int(indices[-1]) + 1)[indices]}


def _per_frame_array(path: Path, frames: int | None, shape: str, fits) -> np.ndarray:
    """A float32 ``.npy`` of one row per video frame whose shape ``fits`` (described as ``shape``), with at least
    ``frames`` rows; anything else is a :class:`DatasetError`."""
    try:
        values = np.load(path, allow_pickle=False)
    except ARRAY_FILE_ERRORS as err:
        raise DatasetError(path, f"not a readable .npy array: {err}") from None
    if not fits(values) or values.dtype != np.float32:
        raise DatasetError(path, f"expected a {shape} float32 array, got {values.shape} {values.dtype}")
    if frames is not None and len(values) < frames:
        raise DatasetError(path, f"has {len(values)} rows but frame {frames - 1} needs row {frames}")
    return values


def load_kinematics(path: Path, frames: int | None = None) -> np.ndarray:
    """A kinematics file: a 2-D float32 ``.npy`` of ``KINEMATICS_WIDTH`` columns, finite, with at least
    ``frames`` rows; anything else is a :class:`DatasetError`."""
    values = _per_frame_array(path, frames, f"(frames, {KINEMATICS_WIDTH})", lambda v: v.ndim == 2
                              and v.shape[1] == KINEMATICS_WIDTH)
    if not np.isfinite(values).all():
        row = int(np.flatnonzero(~np.isfinite(values).all(axis=1))[0])
        raise DatasetError(path, f"row {row} (frame {row}) holds NaN or inf values")
    return values


def load_boxes(path: Path, frames: int | None = None, size: tuple[int, int] | None = None) -> np.ndarray:
    """A boxes file: a 3-D float32 ``.npy`` of shape (video frames, road users, ``BOX_WIDTH``), columns
    ``BOX_COLUMNS``, finite, with at least ``frames`` rows. A row with score > 0 (a visible road user) needs
    0 <= score <= 1, x1 <= x2, y1 <= y2, a class id of ``BOX_CLASSES`` and, given the frame ``size`` = (H, W),
    to lie inside [0, W] x [0, H]; a row with score 0 is all zeros. Anything else is a :class:`DatasetError`
    naming the first bad frame and road user."""
    values = _per_frame_array(path, frames, f"(frames, road users, {BOX_WIDTH})", lambda v: v.ndim == 3
                              and v.shape[2] == BOX_WIDTH)

    def first(bad: np.ndarray, what: str) -> None:
        if bad.any():
            frame, user = (int(i) for i in np.argwhere(bad)[0])
            raise DatasetError(path, f"frame {frame}, road user {user}: {what} (got {values[frame, user].tolist()})")

    first(~np.isfinite(values).all(axis=2), "NaN or inf values")
    score = values[..., 4]
    shown = score > 0
    first(score < 0, "a negative score")
    first((score == 0) & (values != 0).any(axis=2), "a row with score 0 (not visible) must be all zeros")
    first(shown & (score > 1), "a score above 1")
    first(shown & ((values[..., 0] > values[..., 2]) | (values[..., 1] > values[..., 3])),
          "a box needs x1 <= x2 and y1 <= y2")
    first(shown & ~np.isin(values[..., 5], list(BOX_CLASSES)),
          f"class id must be one of {', '.join(f'{k} ({v})' for k, v in BOX_CLASSES.items())}")
    if size is not None:
        height, width = size
        outside = (values[..., :4] < 0).any(axis=2) | (values[..., [0, 2]] > width).any(axis=2) | \
            (values[..., [1, 3]] > height).any(axis=2)
        first(shown & outside, f"box outside the {width}x{height} frame")
    return values


def read_point_file(path: Path, rows: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Fixations at 0-based ``rows`` of a coordinate file (line k+1 = frame k), checked against the frame size."""
    points, mask = parse_point_lines(path, read_lines(path), rows)
    check_points_inside(path, points, mask, size, rows)
    return points, mask


def check_points_inside(path: Path | str, points: np.ndarray, mask: np.ndarray, size: tuple[int, int],
                        rows: np.ndarray) -> None:
    """Fixations must lie on the frame (x <= W, y <= H); the first offender is reported with its line."""
    height, width = size
    outside = mask & ((points[:, 0] > width) | (points[:, 1] > height))
    if outside.any():
        i = int(np.argmax(outside))
        raise DatasetError(path, f"fixation ({points[i, 0]:g}, {points[i, 1]:g}) lies outside the "
                                 f"{width}x{height} frame", int(rows[i]) + 1)


def gray_to_unit(maps: np.ndarray) -> np.ndarray:
    return maps.astype(np.float32) / 255.0


def unit_to_gray(maps: np.ndarray) -> np.ndarray:
    return np.round(np.clip(maps, 0.0, 1.0) * 255).astype(np.uint8)


class VideoFileDataset(VideoClipDataset):
    """A reader whose every record is one video file (``record.meta["path"]``, frames at ``self.fps``), its
    synthetic extras where :meth:`extras` puts them (DAD and CCD)."""

    fps: float

    @abstractmethod
    def extras(self, video: str) -> dict[str, Path]:
        """The ``risk``, ``events``, ``kinematics`` and ``boxes`` paths of a video file."""

    def risk_path(self, record):
        return self.extras(record.meta["path"])["risk"]

    def events_path(self, record):
        return self.extras(record.meta["path"])["events"]

    def kinematics_path(self, record):
        return self.extras(record.meta["path"])["kinematics"]

    def boxes_path(self, record):
        return self.extras(record.meta["path"])["boxes"]

    def read_frames(self, record, indices):
        return read_frames(record.meta["path"], indices), self.fps

    def frames_path(self, record):
        return record.meta["path"]

    def source_size(self, record):
        return video_size(record.meta["path"])
