"""Hand-built dataset fixtures, written by test code independently of the synthetic generator.

Frames encode their own index so a test can tell which frame it got back: frame k of a video is a flat
colour with red = 10 * k (mod 250), and its saliency map is a flat gray of 5 * k. Flat frames survive the
codecs nearly unchanged, so values can be checked to within a few intensity levels.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import cv2
import numpy as np

H, W = 24, 40  # frame size of every fixture (rows, cols)


def frame_value(k: int) -> int:
    return (10 * k) % 250


def map_value(k: int) -> int:
    return (5 * k) % 250


def make_frames(n: int, size=(H, W)) -> np.ndarray:
    """(n, H, W, 3) uint8 RGB, frame k = (10k, 128, 40)."""
    frames = np.zeros((n, *size, 3), np.uint8)
    for k in range(n):
        frames[k] = (frame_value(k), 128, 40)
    return frames


def write_avi(path: Path, frames: np.ndarray, fps: float = 30.0, codec: str = "MJPG") -> None:
    """Write RGB (T,H,W,3) or gray (T,H,W) frames with OpenCV directly (not through drive's writer)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*codec), fps, (frames.shape[2], frames.shape[1]))
    assert writer.isOpened(), path
    for frame in frames:
        writer.write(cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR if frame.ndim == 2 else cv2.COLOR_RGB2BGR))
    writer.release()


def coordinate_lines(n: int, missing=()) -> list[str]:
    """Line k is 'x,y' with x = k + 1, y = 2k + 1 (so every frame's fixation is distinct); '0,0' at ``missing``."""
    return ["0,0" if k in missing else f"{k + 1},{2 * k + 1}" for k in range(n)]


def build_dada_small(root: Path, phase: str = "training", videos: dict | None = None, rows: list[str] | None = None,
                     missing=(3,)) -> Path:
    """A DADA-2000-small phase: ``videos`` maps ``acc/vid`` -> frame count; ``rows`` are the list lines."""
    videos = videos or {"1/001": 12, "2/002": 10}
    rows = rows if rows is not None else ["1/001 1 0 11 8", "2/002 0 2 9 -1", "1/001 1 2 11 8"]
    base = root / phase
    for file_id, n in videos.items():
        acc, vid = file_id.split("/")
        write_avi(base / "rgb_videos" / acc / f"{vid}.avi", make_frames(n))
        maps = np.stack([np.full((H, W), map_value(k), np.uint8) for k in range(n)])
        write_avi(base / "salmap_videos" / acc / f"{vid}.avi", maps)
        write_avi(base / "focus_videos" / acc / f"{vid}.avi", maps)
        coords = base / "coordinate" / acc / f"{vid}_coordinate.txt"
        coords.parent.mkdir(parents=True, exist_ok=True)
        coords.write_text("\n".join(coordinate_lines(n, missing)) + "\n")
    (base / f"{phase}.txt").write_text("".join(r + "\n" for r in rows))
    return root


def build_dad(root: Path, split: str = "training", positives=("000001",), negatives=("000002",),
              frames: int = 100) -> Path:
    for folder, names in (("positive", positives), ("negative", negatives)):
        for name in names:
            write_avi(root / "videos" / split / folder / f"{name}.mp4", make_frames(frames), 20.0, "mp4v")
    return root


def build_dada2000(root: Path, videos: dict | None = None, accident: dict | None = None,
                   splits: dict | None = None) -> Path:
    """Per-frame folders; ``videos`` maps ``cat/vid`` -> frame count, ``accident`` -> 1-based frame (0: none)."""
    videos = videos or {"1/001": 6, "3/014": 5}
    accident = accident if accident is not None else {"1/001": 4, "3/014": 0}
    rows = [["type", "video", "whether an accident occurred (1/0)", "accident frame"]]
    for video_id, n in videos.items():
        cat, vid = video_id.split("/")
        folder = root / cat / vid
        (folder / "images").mkdir(parents=True, exist_ok=True)
        (folder / "maps").mkdir(parents=True, exist_ok=True)
        for k, frame in enumerate(make_frames(n), 1):
            cv2.imwrite(str(folder / "images" / f"{k:04d}.png"), cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
            cv2.imwrite(str(folder / "maps" / f"{k:04d}.png"), np.full((H, W), map_value(k - 1), np.uint8))
        (folder / "fixations.txt").write_text("\n".join(coordinate_lines(n, missing=(1,))) + "\n")
        rows.append([cat, str(int(vid)), str(int(accident[video_id] > 0)), str(accident[video_id])])
    with (root / "annotations.csv").open("w", newline="") as handle:
        csv.writer(handle).writerows(rows)
    for name, ids in (splits or {}).items():
        entries = [[i.split("/"), f"{n:03d}"] for n, i in enumerate(ids, 1)]
        (root / f"{name}_file.json").write_text(json.dumps(entries))
    return root


def build_dad_features(root: Path, split: str = "training", per_clip: bool = False) -> Path:
    """Two clips: one positive (ID b'pos'), one negative (ID b'neg'); data[i, t, n, d] = 1000 i + t + n / 100."""
    t, n, d = 100, 3, 4
    data = np.zeros((2, t, n, d), np.float32)
    for i in range(2):
        data[i] = (1000 * i + np.arange(t)[:, None, None] + np.arange(n)[None, :, None] / 100)
    labels = np.array([[0, 1], [1, 0]])
    det = np.ones((2, t, n - 1, 6), np.float32)
    ids = np.array([b"pos", b"neg"])
    if per_clip:
        folder = root / "vgg16_features" / split
        folder.mkdir(parents=True, exist_ok=True)
        for i in range(2):
            np.savez(folder / f"b001_{ids[i].decode()}.npz", data=data[i], labels=labels[i], det=det[i], ID=ids[i])
    else:
        folder = root / "features" / split
        folder.mkdir(parents=True, exist_ok=True)
        np.savez(folder / "batch_001.npz", data=data, labels=labels, det=det, ID=ids)
    return root


def crash_line(name: str, first: int, frames: int = 50) -> str:
    """A ``Crash-1500.txt`` line whose frames ``first`` .. ``frames - 1`` are labelled 1."""
    labels = ",".join("1" if k >= first else "0" for k in range(frames))
    return f"{name},[{labels}],285,pXOBXLUWUUc,Day,Normal,Yes"


def ccd_arrays(value: float, label: int, t: int = 50, n: int = 3, d: int = 4) -> dict:
    """One CCD clip's arrays: data[t, n, d] = value + t + n / 100, det boxes of ones, one-hot labels, ID."""
    data = (value + np.arange(t)[:, None, None] + np.arange(n)[None, :, None] / 100 + np.zeros((1, 1, d)))
    return {"data": data.astype(np.float32), "det": np.ones((t, n - 1, 6), np.float32),
            "labels": np.array([0, 1] if label else [1, 0]), "ID": np.array(b"clip")}


def build_ccd_features(root: Path, annotate: bool = True) -> Path:
    """CCD features: positives 000001 (toa 30) and 000002 (first label at frame 0: toa 1), negatives 000001
    and 000003; train.txt lists three of them, test.txt the fourth plus a positive."""
    folder = root / "vgg16_features"
    clips = {"positive/000001.npz": (100.0, 1), "positive/000002.npz": (200.0, 1),
             "negative/000001.npz": (300.0, 0), "negative/000003.npz": (400.0, 0)}
    for relpath, (value, label) in clips.items():
        (folder / relpath).parent.mkdir(parents=True, exist_ok=True)
        np.savez(folder / relpath, **ccd_arrays(value, label))
    (folder / "train.txt").write_text("positive/000001.npz 1\nnegative/000001.npz 0\nnegative/000003.npz 0\n")
    (folder / "test.txt").write_text("positive/000002.npz 1\nnegative/000003.npz 0\n")
    if annotate:
        (root / "videos").mkdir(parents=True, exist_ok=True)
        lines = [crash_line("000001", 30), crash_line("000002", 0)]
        (root / "videos" / "Crash-1500.txt").write_text("".join(line + "\n" for line in lines))
    return root


def build_ccd_videos(root: Path, crash=("000001", "000002"), normal=("000001", "000003"), frames: int = 50,
                     annotate: bool = True) -> Path:
    for folder, names in (("Crash-1500", crash), ("Normal", normal)):
        for name in names:
            write_avi(root / "videos" / folder / f"{name}.mp4", make_frames(frames), 10.0, "mp4v")
    if annotate:
        (root / "videos" / "Crash-1500.txt").write_text("".join(crash_line(n, 30 + i) + "\n"
                                                                for i, n in enumerate(crash)))
    return root


def build_a3d_features(root: Path) -> Path:
    """A3D features: positive/a01 (first label-1 frame 70), positive/a02 (frame 0: toa 1), negative/n01; train.txt
    lists a01 and n01, test.txt a02 and n01. features[t, n, d] = value + t; detections pickled as plain arrays."""
    import pickle

    t, n, d = 100, 3, 4
    clips = {"positive/a01": (10.0, 70), "positive/a02": (20.0, 0), "negative/n01": (30.0, None)}
    for clip_id, (value, first) in clips.items():
        features = (value + np.arange(t)[:, None, None] + np.zeros((1, n, d))).astype(np.float32)
        path = root / "vgg16_features" / f"{clip_id}.npz"
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, features=features)
        det = root / "detections" / f"{clip_id}.pkl"
        det.parent.mkdir(parents=True, exist_ok=True)
        det.write_bytes(pickle.dumps(np.full((t, n - 1, 6), value, np.float32)))
        if first is not None:
            labels = root / "frame_labels" / f"{clip_id.split('/')[1]}.txt"
            labels.parent.mkdir(parents=True, exist_ok=True)
            labels.write_text("".join(f"{k} {int(k >= first)}\n" for k in range(t)))
    (root / "vgg16_features" / "train.txt").write_text("positive/a01.npz 1\nnegative/n01.npz 0\n")
    (root / "vgg16_features" / "test.txt").write_text("positive/a02.npz 1\nnegative/n01.npz 0\n")
    return root
