"""Running a trained agent on any video file: per-frame accident score and fixation, and an overlay video."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import torch

from ..agent import AgentConfig, build_agent
from ..data import Clip, Letterbox
from ..data.video import atomic_write_text, count_frames, read_video, write_video
from ..env import DashCamEnv, EnvConfig, make_observer
from ..vision.saliency import load_saliency_checkpoint
from .checkpoints import load_checkpoint


def load_run(checkpoint: str | Path, device: str = "cpu"):
    """(payload, env config, observer, agent with its weights) of an agent checkpoint of drive-train."""
    payload = load_checkpoint(checkpoint, map_location=device)
    if payload.get("kind") != "agent":
        raise ValueError(f"{checkpoint}: not an agent checkpoint of drive-train")
    env_cfg, agent_cfg = EnvConfig(**payload["config"]["env"]), AgentConfig(**payload["config"]["agent"])
    observer = make_observer(load_saliency_checkpoint(payload["saliency_checkpoint"], device), env_cfg, device)
    agent = build_agent(agent_cfg, payload["state_dim"], -np.ones(3), np.ones(3), device=device)
    agent.restore(payload["agent"])
    return payload, env_cfg, observer, agent


def load_video_clip(path: str | Path, frame_size: tuple[int, int], step_fps: float) -> Clip:
    """The video resampled to ``step_fps`` (every n-th frame) and letterboxed to ``frame_size`` = (H, W)."""
    path = Path(path)
    count = count_frames(path)  # decoded, not the container's claim
    if count == 0:
        raise ValueError(f"{path}: the video has no decodable frame")
    _, fps = read_video(path, [0])
    fps = fps or step_fps
    interval = max(1, round(fps / step_fps))
    frames, _ = read_video(path, range(0, count, interval))
    frames = Letterbox(tuple(frame_size)).frames(frames) if frames.shape[1:3] != tuple(frame_size) else frames
    t = len(frames)
    return Clip(video_id=path.stem, frames=frames, fps=fps / interval, label=0, toa=None,
                fixations=np.zeros((t, 2), np.float32), fixation_mask=np.zeros(t, bool),
                meta={"source_fps": fps, "interval": interval})


def predict(video: str | Path, checkpoint: str | Path, out_dir: str | Path, overlay: bool = False,
            device: str = "cpu") -> dict:
    """Scores and fixations of the agent in ``checkpoint`` on ``video``; writes predictions.{csv,json} (and
    overlay.mp4). Returns the predictions."""
    payload, env_cfg, observer, agent = load_run(checkpoint, device)
    clip = load_video_clip(video, payload["frame_size"], payload["step_fps"])
    env = DashCamEnv([clip], observer, env_cfg, render_mode="rgb_array" if overlay else None)
    obs, _ = env.reset(options={"clip_index": 0})
    hidden = agent.initial_hidden(1)
    rows, frames = [], []
    for _ in range(clip.num_frames):
        if overlay:
            frames.append(env.render())
        with torch.no_grad():
            out = agent.act(obs[None], hidden, deterministic=True)
        action, hidden = out[0], out[-1]
        obs, _, _, truncated, info = env.step(action[0])
        rows.append({"step": info["step"], "time": info["time"], "score": info["score"],
                     "fixation_x": float(info["fixation"][0]), "fixation_y": float(info["fixation"][1])})
    out_dir = Path(out_dir)
    atomic_write_text(out_dir / "predictions.json", json.dumps({"video": str(video), "fps": clip.fps,
                                                                  "frame_size": list(clip.size), "steps": rows}))
    header = "step,time,score,fixation_x,fixation_y\n"
    atomic_write_text(out_dir / "predictions.csv", header + "".join(
        f"{r['step']},{r['time']:.4f},{r['score']:.6f},{r['fixation_x']:.2f},{r['fixation_y']:.2f}\n" for r in rows))
    if overlay:
        write_video(out_dir / "overlay.mp4", np.stack([_with_curve(f, rows, k) for k, f in enumerate(frames)]),
                    clip.fps)
    return {"fps": clip.fps, "steps": rows}


def _with_curve(frame: np.ndarray, rows: list[dict], k: int) -> np.ndarray:
    """The rendered frame with the accident-score curve so far drawn along its bottom."""
    image = frame.copy()
    h, w = image.shape[:2]
    band = max(12, h // 5)
    scores = [r["score"] for r in rows[: k + 1]]
    points = np.array([(int(i * (w - 1) / max(1, len(rows) - 1)), int(h - 2 - s * (band - 4)))
                       for i, s in enumerate(scores)], np.int32)
    cv2.line(image, (0, h - 2 - int(0.5 * (band - 4))), (w - 1, h - 2 - int(0.5 * (band - 4))), (200, 200, 200), 1)
    if len(points) > 1:
        cv2.polylines(image, [points], False, (255, 60, 60), 2, cv2.LINE_AA)
    cv2.putText(image, f"score {scores[-1]:.2f}", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1)
    return image


def score_split(checkpoint: str | Path, split: str, out: str | Path, device: str = "cpu") -> Path:
    """Play the agent of ``checkpoint`` deterministically over a split of its training data; write a score dump."""
    from .episodes import play_dataset
    from .rl import save_scores
    from .saliency import DataConfig, open_split

    payload, env_cfg, observer, agent = load_run(checkpoint, device)
    dataset = open_split(DataConfig(**payload["config"]["data"]), split)

    def policy(obs, hidden):
        out = agent.act(obs, hidden, deterministic=True)
        return out[0], out[-1]

    played = play_dataset(policy, agent.initial_hidden, dataset, observer, env_cfg)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_scores(out, played)
    return out
