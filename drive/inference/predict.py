"""Running a trained agent on any video file: per-frame accident score and fixation, and an overlay video.

Prediction streams: each sampled frame is decoded, letterboxed to the agent's frame size, given its bottom-up
pass and observation, and acted on before the next one is decoded; overlay frames go straight into the video
writer. Memory is therefore bounded by the agent's input (a few frames at its size), whatever the video's
length or resolution. The steps are the DashCam environment's, without rewards, and give the same scores and
fixations as playing the whole clip through :class:`~drive.env.DashCamEnv`.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from ..agent import AgentConfig, build_agent
from ..data import Clip, Letterbox
from ..data.errors import DatasetError
from ..data.transforms import LetterboxGeometry
from ..data.video import VideoStreamWriter, count_frames, iter_frames, read_header
from ..env import EnvConfig, make_observer
from ..env.actions import action_to_fixation, action_to_score
from ..env.dashcam import render_attention
from ..fileio import atomic_write_text
from ..runs.checkpoints import load_checkpoint
from ..vision.attention import AttentionObserver, to_tensor
from ..vision.saliency import load_saliency_checkpoint

log = logging.getLogger("drive.inference.predict")

#: Relative difference between the achieved step rate and the agent's trained rate above which to warn.
RATE_TOLERANCE = 0.10


def load_run(checkpoint: str | Path, device: str = "cpu", cache: bool = True):
    """(payload, env config, observer, agent with its weights) of an agent checkpoint of drive-train.

    ``cache=False`` gives the observer no bottom-up cache (a single pass over a video never hits it, and the
    cache would keep every frame's maps, up to its memory limit).
    """
    payload = load_checkpoint(checkpoint, map_location=device)
    if payload.get("kind") == "baseline":
        raise ValueError(f"{checkpoint}: a checkpoint of drive-train-baseline (a feature anticipator, which reads "
                         "features, not video): score that run from its test_scores.npz with drive-eval")
    if payload.get("kind") != "agent":
        raise ValueError(f"{checkpoint}: not an agent checkpoint of drive-train")
    if payload.get("algo", "sac_drive") != "sac_drive":
        raise ValueError(f"{checkpoint}: a checkpoint of drive-train algo={payload['algo']}; this reads DRIVE's "
                         "agent (algo=sac_drive) only: score that run from its test_scores.npz with drive-eval")
    env_cfg, agent_cfg = EnvConfig(**payload["config"]["env"]), AgentConfig(**payload["config"]["agent"])
    observer_cfg = env_cfg if cache else dataclasses.replace(env_cfg, cache_memory_mb=0.0, cache_dir=None)
    if torch.device(device).type != "cuda":  # bfloat16 autocast is a CUDA switch: float32 elsewhere
        observer_cfg = dataclasses.replace(observer_cfg, autocast_bf16=False)
    observer = make_observer(load_saliency_checkpoint(payload["saliency_checkpoint"], device), observer_cfg, device)
    agent = build_agent(agent_cfg, payload["state_dim"], -np.ones(3), np.ones(3), device=device)
    agent.restore(payload["agent"])
    return payload, env_cfg, observer, agent


# -- sampling and frames ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Sampling:
    """How a video is resampled to the agent's step rate: every ``interval``-th source frame."""

    source_fps: float  # the rate used: the container's, or the trained rate when it declares none
    declared: bool  # whether the container declared a frame rate
    interval: int
    trained_fps: float  # the step rate the agent was trained at

    @property
    def step_fps(self) -> float:
        """Steps per second achieved on this video."""
        return self.source_fps / self.interval

    def warning(self, path: str | Path) -> str | None:
        """A message when the achieved step rate is far (> :data:`RATE_TOLERANCE`) from the trained one."""
        if not self.declared:
            return (f"{path}: the video declares no frame rate; assuming {self.source_fps:g} fps, the agent's "
                    f"trained step rate (times in the output may be wrong)")
        if abs(self.step_fps - self.trained_fps) <= RATE_TOLERANCE * self.trained_fps:
            return None
        return (f"{path}: a {self.source_fps:g} fps video gives {self.step_fps:.2f} steps per second (every "
                f"{self.interval} frame(s)), but the agent was trained at {self.trained_fps:g} steps per second; "
                f"its scores may not be reliable")


def plan_sampling(source_fps: float, trained_fps: float) -> Sampling:
    """Every n-th frame, n = round(source fps / trained step rate) (at least 1)."""
    declared = bool(source_fps and math.isfinite(source_fps) and source_fps > 0)
    fps = float(source_fps) if declared else float(trained_fps)
    return Sampling(fps, declared, max(1, round(fps / trained_fps)), float(trained_fps))


def content_box(source_size: tuple[int, int], frame_size: tuple[int, int]) -> tuple[int, int, int, int]:
    """(top, left, rows, cols) of the picture inside a frame letterboxed from ``source_size`` to ``frame_size``,
    as the dataset readers set ``meta["content_box"]``."""
    if tuple(source_size) == tuple(frame_size):
        return (0, 0, *frame_size)
    geometry = LetterboxGeometry.of(tuple(source_size), tuple(frame_size))
    return (*geometry.offset, *geometry.content_size)


def letterboxed_frames(path: str | Path, frame_size: tuple[int, int], interval: int
                       ) -> tuple[tuple[int, int], Iterator[np.ndarray]]:
    """The source (H, W) and an iterator over the sampled frames, each letterboxed to ``frame_size`` as it is
    decoded (the source-resolution frame is dropped at once). Raises :class:`DatasetError` naming the file
    when it cannot be opened or has no decodable frame."""
    frame_size = (int(frame_size[0]), int(frame_size[1]))
    letterbox = Letterbox(frame_size)
    source = iter_frames(path, interval)
    first = next(source, None)
    if first is None:
        raise DatasetError(path, "the video has no decodable frame")
    source_size = first.shape[:2]

    def frames() -> Iterator[np.ndarray]:
        frame = first
        while frame is not None:
            yield frame if frame.shape[:2] == frame_size else letterbox.frames(frame[None])[0]
            frame = next(source, None)

    return source_size, frames()


def load_video_clip(path: str | Path, frame_size: tuple[int, int], step_fps: float) -> Clip:
    """The whole video as one :class:`Clip`, resampled to ``step_fps`` and letterboxed to ``frame_size`` = (H, W),
    with its content box. It holds every sampled frame at the agent's size; :func:`predict` streams instead."""
    path = Path(path)
    sampling = plan_sampling(read_header(path).fps, step_fps)
    source_size, frames = letterboxed_frames(path, frame_size, sampling.interval)
    frames = np.stack(list(frames))
    t = len(frames)
    return Clip(video_id=path.stem, frames=frames, fps=sampling.step_fps, label=0, toa=None,
                fixations=np.zeros((t, 2), np.float32), fixation_mask=np.zeros(t, bool),
                source_fps=sampling.source_fps,
                meta={"source_fps": sampling.source_fps, "interval": sampling.interval,
                      "content_box": content_box(source_size, frame_size)})


# -- streaming steps ----------------------------------------------------------------------------------------


@dataclass
class StreamStep:
    """One step of :func:`play_stream`: the agent's output for a frame, and what the frame showed it."""

    step: int
    time: float  # seconds, as the environment reports it
    score: float  # accident score of this frame
    fixation: tuple[float, float]  # (x, y) pixels: where the agent looks at the next frame
    frame: np.ndarray  # (H, W, 3) uint8, the frame at the agent's size
    fused: torch.Tensor  # (1, h, w) the fused saliency the agent observed
    looked_at: torch.Tensor | None  # (2,) where the agent looked at this frame (None on the first)

    @property
    def row(self) -> dict:
        return {"step": self.step, "time": self.time, "score": self.score,
                "fixation_x": self.fixation[0], "fixation_y": self.fixation[1]}


def apply_action(action: np.ndarray, box: torch.Tensor, observer: AttentionObserver
                 ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The reward-free part of the environment's step for one (3,) action: (score (1,), fixation (1, 2) in
    pixels of the content ``box`` (1, 4), rho (1,) for the next observation), as BatchDashCamEnv.step does."""
    actions = torch.as_tensor(np.asarray(action, np.float32), dtype=torch.float32, device=observer.device)
    actions = actions.reshape(1, -1)
    if actions.shape[1] != 3:
        raise ValueError(f"an action must be [score, x, y], got {tuple(actions.shape)}")
    if not torch.isfinite(actions).all():
        raise ValueError("the agent's action contains NaN or inf")
    actions = actions.clamp(-1, 1)
    score = action_to_score(actions[:, 0])
    return score, action_to_fixation(actions[:, 1:], box), observer.next_rho(score)


def _batches(frames: Iterable[np.ndarray], size: int) -> Iterator[np.ndarray]:
    batch: list[np.ndarray] = []
    for frame in frames:
        batch.append(frame)
        if len(batch) == size:
            yield np.stack(batch)
            batch = []
    if batch:
        yield np.stack(batch)


def play_stream(frames: Iterable[np.ndarray], observer: AttentionObserver, agent, box: tuple[int, int, int, int],
                fps: float) -> Iterator[StreamStep]:
    """Play the agent deterministically over ``frames`` ((H, W, 3) uint8 at its size, consumed lazily), one
    step per frame, as :class:`~drive.env.DashCamEnv` plays a clip of them with content box ``box``.

    Bottom-up maps are computed for ``observer.chunk`` frames at a time, the batches the environment uses for a
    whole clip, so the results are identical to it; at most that many frames are held ahead of the step.
    """
    device = observer.device
    box_t = torch.tensor(box, dtype=torch.float32, device=device)[None]
    hidden = agent.initial_hidden(1)
    fixation = rho = None
    step = 0
    for batch in _batches(frames, observer.chunk):
        bottom_up, features = observer.bottom_up(batch)
        for j in range(len(batch)):
            if fixation is None:  # the first observation is bottom-up only: the agent has not looked yet
                state, fused = observer.observe(None, bottom_up[j:j + 1], features[j:j + 1], None,
                                                torch.zeros(1, device=device))
            else:
                images = to_tensor(torch.as_tensor(batch[j:j + 1]), device)
                state, fused = observer.observe(images, bottom_up[j:j + 1], features[j:j + 1], fixation, rho)
            looked_at = None if fixation is None else fixation[0]
            with torch.no_grad():
                out = agent.act(state.cpu().numpy().astype(np.float32), hidden, deterministic=True)
            action, hidden = out[0][0], out[-1]
            score, fixation, rho = apply_action(action, box_t, observer)
            point = fixation[0].cpu().numpy()
            yield StreamStep(step=step, time=float(np.float32(step / fps)), score=float(score.cpu().numpy()[0]),
                             fixation=(float(point[0]), float(point[1])), frame=batch[j], fused=fused[0],
                             looked_at=looked_at)
            step += 1


def render_step(frame: np.ndarray, fused: torch.Tensor, looked_at: torch.Tensor | None) -> np.ndarray:
    """The frame with the fused saliency and the agent's fixation, drawn as ``DashCamEnv.render`` draws it."""
    return render_attention(frame, fused, looked_at)


def with_curve(frame: np.ndarray, scores: np.ndarray, total: int) -> np.ndarray:
    """The rendered frame with the accident-score curve so far (``scores`` of steps 0..k) drawn along its
    bottom; x is scaled so that ``total`` steps span the width."""
    image = frame.copy()
    h, w = image.shape[:2]
    band = max(12, h // 5)
    scores = np.asarray(scores, np.float64)
    x = np.minimum((np.arange(len(scores)) * (w - 1) / max(1, total - 1)).astype(np.int64), w - 1)
    y = (h - 2 - scores * (band - 4)).astype(np.int64)
    points = np.stack([x, y], axis=1).astype(np.int32)
    cv2.line(image, (0, h - 2 - int(0.5 * (band - 4))), (w - 1, h - 2 - int(0.5 * (band - 4))), (200, 200, 200), 1)
    if len(points) > 1:
        cv2.polylines(image, [points], False, (255, 60, 60), 2, cv2.LINE_AA)
    cv2.putText(image, f"score {scores[-1]:.2f}", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1)
    return image


def expected_steps(path: str | Path, declared_frames: int, interval: int) -> int:
    """Steps a video will give, known before decoding: from the container's frame count, or counted."""
    frames = declared_frames or count_frames(path)
    return max(1, math.ceil(frames / interval))


# -- the entry point ----------------------------------------------------------------------------------------


def predict(video: str | Path, checkpoint: str | Path, out_dir: str | Path, overlay: bool = False,
            device: str = "cpu") -> dict:
    """Scores and fixations of the agent in ``checkpoint`` on ``video``; writes predictions.{csv,json} (and
    overlay.mp4). Returns the predictions, with ``warnings`` (also logged) about the video's frame rate.

    Raises :class:`~drive.data.errors.DatasetError` naming the video when it is missing, unreadable or has no
    decodable frame.
    """
    video, out_dir = Path(video), Path(out_dir)
    header = read_header(video)  # fail on a bad file before loading any model
    payload, _, observer, agent = load_run(checkpoint, device, cache=False)
    frame_size = (int(payload["frame_size"][0]), int(payload["frame_size"][1]))
    sampling = plan_sampling(header.fps, payload["step_fps"])
    warnings = [w for w in [sampling.warning(video)] if w]
    for message in warnings:
        log.warning(message)
    source_size, frames = letterboxed_frames(video, frame_size, sampling.interval)
    box = content_box(source_size, frame_size)
    steps = play_stream(frames, observer, agent, box, sampling.step_fps)
    rows: list[dict] = []
    if overlay:
        total = expected_steps(video, header.frame_count, sampling.interval)
        scores: list[float] = []
        with VideoStreamWriter(out_dir / "overlay.mp4", sampling.step_fps) as writer:
            for s in steps:
                rows.append(s.row)
                scores.append(s.score)
                writer.write(with_curve(render_step(s.frame, s.fused, s.looked_at), np.asarray(scores), total))
    else:
        rows = [s.row for s in steps]
    # a container's count may be one frame off for some codecs; more than that missing is a damaged file
    declared = expected_steps(video, header.frame_count, sampling.interval) if header.frame_count else 0
    if len(rows) < math.ceil((header.frame_count - 1) / sampling.interval):
        warnings.append(f"{video}: the container declares {header.frame_count} frames ({declared} steps) but only "
                        f"{len(rows)} step(s) decoded; the file may be truncated or damaged, and the predictions "
                        f"cover its first {len(rows) / sampling.step_fps:.2f} s only")
        log.warning(warnings[-1])
    atomic_write_text(out_dir / "predictions.json", json.dumps({
        "video": str(video), "fps": sampling.step_fps, "frame_size": list(frame_size),
        "source_fps": sampling.source_fps, "interval": sampling.interval, "source_size": list(source_size),
        "content_box": list(box), "warnings": warnings, "steps": rows}))
    header_line = "step,time,score,fixation_x,fixation_y\n"
    atomic_write_text(out_dir / "predictions.csv", header_line + "".join(
        f"{r['step']},{r['time']:.4f},{r['score']:.6f},{r['fixation_x']:.2f},{r['fixation_y']:.2f}\n" for r in rows))
    return {"fps": sampling.step_fps, "steps": rows, "warnings": warnings, "content_box": box}


def score_split(checkpoint: str | Path, split: str, out: str | Path, device: str = "cpu") -> Path:
    """Play the agent of ``checkpoint`` deterministically over a split of its training data; write a score dump."""
    from ..data import DataConfig, open_split
    from ..evaluation.dumps import save_scores
    from .episodes import play_dataset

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
