"""The score dump (``test_scores.npz``): what a run's test played, written by every learner and read by
``drive-eval``, the results tables and the comparison table. One format, its writer and its reader together."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..fileio import ARRAY_FILE_ERRORS, partial_path

#: Per-clip event steps a score dump carries (synthetic data): dump key -> the Clip.meta key it comes from.
EVENT_KEYS = {"onsets": "onset", "cues": "cue", "near_miss_onsets": "near_miss_onset"}


class DumpError(ValueError):
    """A score dump is missing, unreadable or not a score dump; the message names the file."""


def event_step(meta: dict, name: str) -> int | None:
    """A clip's synthetic event step for a score dump: -1 for none, None where the dataset never records it."""
    return None if name not in meta else (-1 if meta[name] is None else int(meta[name]))


def _recorded(values) -> bool:
    """Whether every clip has a value (the event steps of synthetic data; None where a dataset has none)."""
    return values is not None and len(values) > 0 and all(v is not None for v in values)


def save_scores(path: Path, played: dict) -> None:
    """A score dump: ``scores`` (N, T_max) padded with NaN, ``lengths`` (N,), ``labels``, ``toas`` (steps),
    ``fps``, ``video_ids``, fixations (N, T_max, 2) with their ground truth and mask, ``risk`` (N, T_max)
    seconds to collision when every clip has it (synthetic data), and the (N,) int64 event steps ``onsets``,
    ``cues`` and ``near_miss_onsets`` (-1 where a clip has no such event), each when every clip records it
    (synthetic data). No pickled objects."""
    lengths = np.array([len(s) for s in played["scores"]])
    width = int(lengths.max())

    def pad(arrays, fill, tail=()):
        out = np.full((len(arrays), width, *tail), fill, dtype=np.float32 if fill is not False else bool)
        for i, a in enumerate(arrays):
            out[i, : len(a)] = a
        return out

    tmp = partial_path(path)
    np.savez(tmp, scores=pad(played["scores"], np.nan), lengths=lengths, labels=played["labels"],
             toas=played["toas"], fps=played["fps"], video_ids=np.array(played["video_ids"], dtype=str),
             fixations=pad(played["fixations"], np.nan, (2,)), gt_fixations=pad(played["gt_fixations"], np.nan, (2,)),
             gt_fixation_mask=pad(played["gt_fixation_mask"], False),
             **({"risk": pad(played["risk"], np.inf)} if all(r is not None for r in played["risk"]) else {}),
             **{key: np.asarray(played[key], np.int64) for key in EVENT_KEYS if _recorded(played.get(key))})
    tmp.replace(path)


def load_dump(path: str | Path) -> dict:
    """A score dump as per-clip lists (scores, fixations) and per-clip arrays; raises on a malformed file."""
    path = Path(path)
    if not path.is_file():
        raise DumpError(f"{path}: no such score dump")
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = {"scores", "lengths", "labels", "toas", "fps"} - set(data.files)
            raw = {k: data[k] for k in data.files} if not missing else None
    except ARRAY_FILE_ERRORS as err:  # empty, truncated, a member failing its CRC
        raise DumpError(f"{path}: not a readable score dump ({type(err).__name__}: {err})") from None
    if missing:
        raise DumpError(f"{path}: not a score dump (missing {sorted(missing)})")
    lengths = raw["lengths"].astype(int)
    clip = {key: [raw[key][i, :n] for i, n in enumerate(lengths)]
            for key in ("scores", "fixations", "gt_fixations", "gt_fixation_mask", "risk") if key in raw}
    events = {key: raw[key].astype(int) for key in EVENT_KEYS if key in raw}
    dump = {"labels": raw["labels"], "toas": raw["toas"], "fps": raw["fps"], "lengths": lengths,
            "video_ids": raw.get("video_ids", np.arange(len(lengths)).astype(str)), **clip, **events}
    return dump
