"""Video files: decode the sampled frames of a video in one sequential pass, count frames, write atomically.

Seeking with ``CAP_PROP_POS_FRAMES`` per frame (what the reference does) is slow on XVID/DIVX and not
frame-accurate with every codec, so frames are decoded in order and the unwanted ones are only grabbed.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..fileio import partial_path
from .errors import DatasetError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")

#: FourCC per container suffix used by :func:`write_video` when no codec is given.
DEFAULT_CODECS = {".avi": "XVID", ".mp4": "mp4v"}


def _open(path: Path) -> cv2.VideoCapture:
    if not path.is_file():
        raise DatasetError(path, "video file not found")
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise DatasetError(path, "cannot open video (unreadable or unsupported codec)")
    return cap


def read_frames(path: str | Path, indices: Sequence[int], gray: bool = False) -> np.ndarray:
    """Decode the frames at sorted 0-based ``indices`` of a video.

    Returns (T, H, W, 3) uint8 RGB, or (T, H, W) uint8 when ``gray``. Raises :class:`DatasetError` naming the
    file when it cannot be opened or ends before the last requested index.
    """
    return read_video(path, indices, gray)[0]


def read_video(path: str | Path, indices: Sequence[int], gray: bool = False) -> tuple[np.ndarray, float]:
    """:func:`read_frames` and the frame rate the container declares (0.0 when it declares none)."""
    path = Path(path)
    wanted = np.asarray(indices, dtype=np.int64)
    if len(wanted) == 0:
        raise DatasetError(path, "no frames requested")
    if wanted[0] < 0 or np.any(np.diff(wanted) <= 0):
        raise DatasetError(path, f"frame indices must be increasing and >= 0, got {wanted[:5].tolist()}...")
    cap = _open(path)
    fps = float(cap.get(cv2.CAP_PROP_FPS))
    out: list[np.ndarray] = []
    try:
        position, k = 0, 0
        while k < len(wanted):
            if position == wanted[k]:
                ok, frame = cap.read()
                if not ok:
                    break
                code = cv2.COLOR_BGR2GRAY if gray else cv2.COLOR_BGR2RGB
                out.append(cv2.cvtColor(frame, code))
                k += 1
            elif not cap.grab():
                break
            position += 1
    finally:
        cap.release()
    if len(out) < len(wanted):
        raise DatasetError(path, f"video has {position} frames, but frame {int(wanted[len(out)])} was asked for")
    return np.stack(out), fps


def count_frames(path: str | Path) -> int:
    """Number of decodable frames (counted by grabbing each; container headers are not trusted)."""
    cap = _open(Path(path))
    n = 0
    try:
        while cap.grab():
            n += 1
    finally:
        cap.release()
    return n


def video_size(path: str | Path) -> tuple[int, int]:
    """(H, W) of a video's frames in pixels."""
    cap = _open(Path(path))
    try:
        ok, frame = cap.read()
    finally:
        cap.release()
    if not ok:
        raise DatasetError(path, "video has no decodable frame")
    return frame.shape[0], frame.shape[1]


def write_video(path: str | Path, frames: np.ndarray, fps: float, codec: str | None = None) -> None:
    """Write (T, H, W, 3) RGB or (T, H, W) gray uint8 frames; the file appears only when complete."""
    path = Path(path)
    frames = np.asarray(frames)
    if frames.dtype != np.uint8 or frames.ndim not in (3, 4) or len(frames) == 0:
        raise ValueError(f"{path}: frames must be a non-empty (T, H, W[, 3]) uint8 array, got "
                         f"{frames.shape} {frames.dtype}")
    codec = codec or DEFAULT_CODECS.get(path.suffix.lower(), "MJPG")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = partial_path(path)
    height, width = frames.shape[1:3]
    writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*codec), float(fps), (width, height))
    if not writer.isOpened():
        raise OSError(f"{path}: OpenCV cannot write codec {codec!r}")
    try:
        for frame in frames:
            bgr = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR if frame.ndim == 2 else cv2.COLOR_RGB2BGR)
            writer.write(bgr)
    finally:
        writer.release()
    os.replace(tmp, path)


@dataclass(frozen=True)
class VideoHeader:
    """What a video's container declares, before any frame is decoded (claims, not counts)."""

    fps: float  # frames per second; 0.0 when the container declares none (or nonsense)
    frame_count: int  # number of frames; 0 when the container declares none
    size: tuple[int, int]  # (H, W) in pixels


def read_header(path: str | Path) -> VideoHeader:
    """The container's frame rate, frame count and frame size; raises :class:`DatasetError` naming the file when
    it is missing or cannot be opened."""
    cap = _open(Path(path))
    try:
        fps = float(cap.get(cv2.CAP_PROP_FPS))
        count = cap.get(cv2.CAP_PROP_FRAME_COUNT)
        size = (int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)), int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)))
    finally:
        cap.release()
    fps = fps if np.isfinite(fps) and fps > 0 else 0.0
    count = int(count) if np.isfinite(count) and count > 0 else 0
    return VideoHeader(fps, count, size)


def iter_frames(path: str | Path, interval: int = 1, gray: bool = False) -> Iterator[np.ndarray]:
    """Frames 0, ``interval``, 2 * ``interval``, ... of a video, decoded one at a time in one sequential pass
    (the others are only grabbed), as (H, W, 3) RGB or (H, W) gray uint8, until the video ends.

    Only the frame being yielded is held, so memory does not depend on the video's length. The file is opened
    at the first ``next()`` (a missing or unreadable one raises :class:`DatasetError` naming it) and released
    when the iterator is exhausted or closed.
    """
    if interval < 1:
        raise ValueError(f"interval must be >= 1, got {interval}")
    cap = _open(Path(path))
    code = cv2.COLOR_BGR2GRAY if gray else cv2.COLOR_BGR2RGB
    try:
        position = 0
        while True:
            if position % interval == 0:
                ok, frame = cap.read()
                if not ok:
                    return
                yield cv2.cvtColor(frame, code)
            elif not cap.grab():
                return
            position += 1
    finally:
        cap.release()


class VideoStreamWriter:
    """Write a video one frame at a time; the file appears at ``path`` only when closed after a clean write.

    Frames go to a hidden temporary file beside ``path`` (``.<stem>.<pid>.partial<suffix>``), renamed into place
    by :meth:`close`; :meth:`abort` (or leaving a ``with`` block by an exception) deletes it instead. The frame
    size is taken from the first frame, and every later frame must match it. Frames are (H, W, 3) RGB or (H, W)
    gray uint8, as for :func:`write_video`.
    """

    def __init__(self, path: str | Path, fps: float, codec: str | None = None):
        self.path = Path(path)
        self.fps = float(fps)
        self.codec = codec or DEFAULT_CODECS.get(self.path.suffix.lower(), "MJPG")
        self.tmp = partial_path(self.path)
        self.size: tuple[int, int] | None = None  # (H, W), set by the first frame
        self.count = 0
        self._writer: cv2.VideoWriter | None = None
        self._state = "open"  # then "closed" (the file is in place) or "aborted" (nothing was kept)

    def write(self, frame: np.ndarray) -> None:
        if self._state != "open":
            raise ValueError(f"{self.path}: the writer is {self._state}")
        frame = np.asarray(frame)
        if frame.dtype != np.uint8 or not (frame.ndim == 2 or (frame.ndim == 3 and frame.shape[2] == 3)):
            raise ValueError(f"{self.path}: a frame must be (H, W[, 3]) uint8, got {frame.shape} {frame.dtype}")
        if self._writer is None:
            self.size = frame.shape[:2]
            self.path.parent.mkdir(parents=True, exist_ok=True)
            writer = cv2.VideoWriter(str(self.tmp), cv2.VideoWriter_fourcc(*self.codec), self.fps,
                                     (self.size[1], self.size[0]))
            if not writer.isOpened():
                writer.release()
                self.tmp.unlink(missing_ok=True)
                raise OSError(f"{self.path}: OpenCV cannot write codec {self.codec!r}")
            self._writer = writer
        elif frame.shape[:2] != self.size:
            raise ValueError(f"{self.path}: frame {self.count} is {frame.shape[:2]}, the video is {self.size}")
        self._writer.write(cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR if frame.ndim == 2 else cv2.COLOR_RGB2BGR))
        self.count += 1

    def close(self) -> Path:
        """Finish the file and move it into place; a video needs at least one frame."""
        if self._state == "closed":
            return self.path
        if self._state == "aborted":
            raise ValueError(f"{self.path}: the writer was aborted")
        if self._writer is None:
            self.abort()
            raise ValueError(f"{self.path}: no frame was written")
        self._writer.release()
        self._state = "closed"
        os.replace(self.tmp, self.path)
        return self.path

    def abort(self) -> None:
        """Stop and delete the temporary file; ``path`` is left as it was."""
        if self._state == "closed":
            return
        if self._writer is not None:
            self._writer.release()
        self._state = "aborted"
        self.tmp.unlink(missing_ok=True)

    def __enter__(self) -> VideoStreamWriter:
        return self

    def __exit__(self, kind, value, traceback) -> None:
        if kind is None:
            self.close()
        else:
            self.abort()


def read_image(path: str | Path, gray: bool = False) -> np.ndarray:
    """One image file as (H, W, 3) RGB or (H, W) gray uint8."""
    flag = cv2.IMREAD_GRAYSCALE if gray else cv2.IMREAD_COLOR
    image = cv2.imread(str(path), flag)
    if image is None:
        raise DatasetError(path, "image file missing or unreadable")
    return image if gray else cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def write_image(path: str | Path, image: np.ndarray) -> None:
    """Write an RGB or gray uint8 image atomically (format from the suffix)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = partial_path(path)
    bgr = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    if not cv2.imwrite(str(tmp), bgr):
        raise OSError(f"{path}: cannot write image")
    os.replace(tmp, path)
