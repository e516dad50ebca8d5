"""Playing a policy over every clip of a dataset: the scores, fixations and labels evaluation needs."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ..data import Clip
from ..env import BatchDashCamEnv, EnvConfig
from ..fileio import partial_path
from ..vision.attention import AttentionObserver

# A policy maps (obs (B, D), recurrent state) to (actions (B, 3) in [-1, 1], new recurrent state).
Policy = Callable[[np.ndarray, object], tuple[np.ndarray, object]]
KEYS = ("scores", "fixations", "gt_fixations", "gt_fixation_mask", "rewards", "labels", "toas", "fps", "video_ids",
        "risk", "onsets", "cues", "near_miss_onsets")
#: Per-clip event steps a score dump carries (synthetic data): dump key -> the Clip.meta key it comes from.
EVENT_KEYS = {"onsets": "onset", "cues": "cue", "near_miss_onsets": "near_miss_onset"}


def play_dataset(policy: Policy, initial_hidden: Callable[[int], object], dataset: Sequence[Clip],
                 observer: AttentionObserver, config: EnvConfig, batch_size: int = 4) -> dict:
    """Run ``policy`` once over every clip, up to ``batch_size`` clips at a time, and collect per-step outputs.

    Returns ``scores`` (list of (T_i,) arrays in [0, 1]), ``fixations`` and ``gt_fixations`` (lists of (T_i, 2)
    pixels; the ground truth is the next frame's, as the fixation reward uses), ``gt_fixation_mask``, ``rewards``,
    and ``labels`` (N,), ``toas`` (N,) step indices (-1 for negatives), ``fps`` (N,), ``video_ids``. Every clip
    is played exactly once, in dataset order: no clip is dropped for an incomplete last batch (B26). ``risk``
    holds each clip's ground-truth time to collision per step (synthetic data) or None. ``onsets``, ``cues``
    and ``near_miss_onsets`` hold each clip's hazard onset, visible-cue and near-miss onset steps (step t plays
    frame t, so ``Clip.meta``'s step indices are played steps), -1 where the clip has no such event, or None
    for a clip whose dataset records no events (real data).
    """
    out: dict[str, list] = {k: [] for k in KEYS}
    for first in range(0, len(dataset), batch_size):
        indices = list(range(first, min(first + batch_size, len(dataset))))
        env = BatchDashCamEnv(dataset, observer, config, batch_size=len(indices), shuffle=False, autoreset=False)
        env.reset(indices=indices)
        if len({e.length for e in env.episodes}) > 1:  # clips of different lengths are played one by one
            for index in indices:
                _play(policy, initial_hidden, BatchDashCamEnv(dataset, observer, config, 1, False, False), [index], out)
        else:
            _play(policy, initial_hidden, env, indices, out)
    for key in ("labels", "toas", "fps"):
        out[key] = np.asarray(out[key])
    return out


def _play(policy, initial_hidden, env: BatchDashCamEnv, indices: list[int], out: dict) -> None:
    obs, _ = env.reset(indices=indices)
    hidden = initial_hidden(len(indices))
    record: dict[str, list] = {k: [] for k in ("score", "fixation", "gt_fixation", "gt_fixation_mask", "reward")}
    for _ in range(env.episodes[0].length):
        actions, hidden = policy(obs, hidden)
        obs, reward, _, _, info = env.step(actions)
        for key in ("score", "fixation", "gt_fixation", "gt_fixation_mask"):
            record[key].append(info[key])
        record["reward"].append(reward)
    stacked = {k: np.stack(v, axis=1) for k, v in record.items()}  # (B, T, ...)
    for i, episode in enumerate(env.episodes):
        out["scores"].append(stacked["score"][i].astype(np.float32))
        out["fixations"].append(stacked["fixation"][i].astype(np.float32))
        out["gt_fixations"].append(stacked["gt_fixation"][i].astype(np.float32))
        out["gt_fixation_mask"].append(stacked["gt_fixation_mask"][i].astype(bool))
        out["rewards"].append(stacked["reward"][i].astype(np.float32))
        out["labels"].append(episode.clip.label)
        out["toas"].append(episode.toa)
        out["fps"].append(episode.clip.fps)
        out["video_ids"].append(episode.clip.video_id)
        out["risk"].append(episode.clip.risk)  # synthetic ground-truth time to collision, or None
        for key, name in EVENT_KEYS.items():
            out[key].append(event_step(episode.clip.meta, name))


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
