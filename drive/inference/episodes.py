"""Playing a policy over every clip of a dataset: the scores, fixations and labels evaluation needs."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..data import Clip
from ..env import BatchDashCamEnv, EnvConfig
from ..evaluation.dumps import EVENT_KEYS, event_step
from ..vision.attention import AttentionObserver

# A policy maps (obs (B, D), recurrent state) to (actions (B, 3) in [-1, 1], new recurrent state).
Policy = Callable[[np.ndarray, object], tuple[np.ndarray, object]]
KEYS = ("scores", "fixations", "gt_fixations", "gt_fixation_mask", "rewards", "labels", "toas", "fps", "video_ids",
        "risk", "onsets", "cues", "near_miss_onsets")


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
