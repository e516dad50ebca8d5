"""Recording what the agent sees and does on one clip, step by step, for the attention figures.

Per step t: the frame, the bottom-up saliency of the frame, the frame foveated at the fixation chosen at t-1
and its (top-down) saliency, the fused map with its rho, the agent's fixation for frame t and the ground truth,
and the accident score. Maps are min-max normalised at the network's output resolution. ``mask_radius``
re-plays the clip with the region the agent attends to blacked out (the paper's attention intervention).
"""

from __future__ import annotations

import numpy as np
import torch

from ..env import BatchDashCamEnv, EnvConfig
from ..vision.attention import AttentionObserver, to_tensor


def record_attention(policy, initial_hidden, dataset, index: int, observer: AttentionObserver,
                     config: EnvConfig, mask_radius: float | None = None) -> dict:
    """Arrays of one clip: frames (T, H, W, 3) uint8, bottom_up / top_down / fused (T, h, w), foveated
    (T, H, W, 3) uint8, rho (T,), fixation (T, 2) pixels where the agent looks at frame t (NaN at t = 0),
    gt_fixation (T, 2) and gt_mask (T,), score (T,), plus label, toa (step, -1), fps and video_id."""
    env = BatchDashCamEnv(dataset, observer, config, batch_size=1, shuffle=False, autoreset=False)
    obs, _ = env.reset(indices=[index])
    episode = env.episodes[0]
    clip = episode.clip
    if mask_radius is not None:  # intervention: black out the attended region in every frame as it is played
        episode = _masked(env, episode, policy, initial_hidden, mask_radius)
        obs = env._states()
    hidden = initial_hidden(1)
    keys = ("bottom_up", "top_down", "fused", "foveated", "rho", "fixation", "score", "frames")
    out: dict[str, list] = {k: [] for k in keys}
    rho, looking = 0.0, None
    for t in range(episode.length):
        frame = episode.frames[t]
        out["frames"].append(frame.cpu().numpy())
        out["bottom_up"].append(episode.bottom_up[t, 0].cpu().numpy())
        out["fused"].append(episode.fused[0].cpu().numpy())
        out["rho"].append(rho)
        if looking is None:
            out["top_down"].append(np.full(episode.bottom_up.shape[-2:], np.nan, np.float32))
            out["foveated"].append(frame.cpu().numpy())
            out["fixation"].append(np.full(2, np.nan, np.float32))
        else:
            images = to_tensor(frame[None], observer.device)
            foveated = observer.foveator(images, looking[None])
            out["top_down"].append(observer.saliency(foveated)[0][0, 0].cpu().numpy())
            out["foveated"].append((foveated[0].permute(1, 2, 0).clamp(0, 1) * 255).round().byte().cpu().numpy())
            out["fixation"].append(looking.cpu().numpy())
        actions, hidden = policy(obs, hidden)
        obs, _, _, _, info = env.step(actions)
        out["score"].append(float(info["score"][0]))
        rho, looking = float(info["rho"][0]), torch.as_tensor(info["fixation"][0], device=observer.device)
    record = {k: np.stack(v) if k != "rho" else np.array(v, np.float32) for k, v in out.items()}
    record["score"] = np.array(out["score"], np.float32)
    record.update(gt_fixation=clip.fixations, gt_mask=clip.fixation_mask, label=clip.label,
                  toa=-1 if clip.toa is None else clip.toa, fps=clip.fps, video_id=clip.video_id)
    return record


def _masked(env: BatchDashCamEnv, episode, policy, initial_hidden, radius: float):
    """Play the clip once to find where the agent looks, then reload it with those regions blacked out."""
    looks = record_attention(policy, initial_hidden, env.dataset, episode.index, env.observer, env.config)["fixation"]
    frames = episode.clip.frames.copy()
    height, width = frames.shape[1:3]
    rows, cols = np.mgrid[:height, :width]
    for t, (x, y) in enumerate(looks):
        if np.isfinite(x):
            frames[t][(cols - x) ** 2 + (rows - y) ** 2 <= radius**2] = 0
    masked_clip = type(episode.clip)(**{**episode.clip.__dict__, "frames": frames})
    env.dataset = [masked_clip]
    env.reset(indices=[0])
    return env.episodes[0]
