"""Attention figures: per-step maps, the fixation trajectory, the score curve, the intervention, overlays."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..data.video import write_video


def _figure(*args, **kwargs):
    # pyplot, so that a notebook shows the figure inline; headless, matplotlib falls back to Agg by itself
    import matplotlib.pyplot as plt

    return plt.subplots(*args, **kwargs)


def heat(saliency: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """A [0, 1] map (NaN: none) as a (H, W, 3) RGB uint8 jet image at ``size`` = (H, W)."""
    values = np.nan_to_num(np.clip(saliency, 0, 1), nan=0.0)
    image = cv2.applyColorMap((values * 255).astype(np.uint8), cv2.COLORMAP_JET)
    image = cv2.resize(image, (size[1], size[0]), interpolation=cv2.INTER_LINEAR)
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)  # OpenCV's colour maps are BGR


def overlay(frame: np.ndarray, saliency: np.ndarray | None = None, fixation=None, gt_fixation=None,
            alpha: float = 0.4) -> np.ndarray:
    """The RGB frame with a saliency map blended in, the agent's fixation (white ring) and the ground truth
    (green cross). Points are (x, y) pixels; NaN or None draws nothing."""
    image = frame.copy()
    height, width = frame.shape[:2]
    if saliency is not None:
        image = cv2.addWeighted(image, 1 - alpha, heat(saliency, (height, width)), alpha, 0)
    radius = max(3, width // 40)
    if fixation is not None and np.all(np.isfinite(fixation)):
        cv2.circle(image, tuple(int(round(v)) for v in fixation), radius, (255, 255, 255), 2, cv2.LINE_AA)
    if gt_fixation is not None and np.all(np.isfinite(gt_fixation)):
        x, y = (int(round(v)) for v in gt_fixation)
        cv2.drawMarker(image, (x, y), (0, 255, 0), cv2.MARKER_CROSS, 2 * radius, 2)
    return image


def attention_grid(record: dict, steps: list[int]):
    """Rows: frame with fixations, bottom-up saliency, the foveated frame with its top-down saliency, the fused
    map with rho; one column per step."""
    figure, axes = _figure(4, len(steps), figsize=(3.2 * len(steps), 7.5), squeeze=False)
    for col, t in enumerate(steps):
        gt = record["gt_fixation"][t] if record["gt_mask"][t] else None
        panels = [
            (overlay(record["frames"][t], None, record["fixation"][t], gt), f"t = {t / record['fps']:.2f} s"),
            (overlay(record["frames"][t], record["bottom_up"][t]), "bottom-up"),
            (overlay(record["foveated"][t], record["top_down"][t]), "foveated, top-down"),
            (overlay(record["frames"][t], record["fused"][t]), f"fused, rho = {record['rho'][t]:.2f}"),
        ]
        for row, (image, title) in enumerate(panels):
            axes[row, col].imshow(image)
            axes[row, col].set_title(title, fontsize=8)
            axes[row, col].axis("off")
    figure.tight_layout()
    return figure


def fixation_trajectory(record: dict):
    """The agent's fixation x and y over time against the ground truth (pixels)."""
    figure, axes = _figure(1, 2, figsize=(10, 3))
    t = np.arange(len(record["score"])) / record["fps"]
    gt = np.where(record["gt_mask"][:, None], record["gt_fixation"], np.nan)
    for i, name in enumerate(("x", "y")):
        axes[i].plot(t, record["fixation"][:, i], label="agent")
        axes[i].plot(t, gt[:, i], "g.", label="ground truth")
        axes[i].set(xlabel="time (s)", ylabel=f"{name} (pixels)")
        axes[i].legend(fontsize=8)
    figure.tight_layout()
    return figure


def score_curve(record: dict, threshold: float = 0.5, ax=None):
    """The accident score over time, the threshold, and the accident time (positives)."""
    figure = None
    if ax is None:
        figure, ax = _figure(figsize=(6, 3))
    t = np.arange(len(record["score"])) / record["fps"]
    ax.plot(t, record["score"], label="accident score")
    ax.axhline(threshold, color="k", linestyle=":", label="threshold")
    if record["toa"] >= 0:
        ax.axvline(record["toa"] / record["fps"], color="r", linestyle="--", label="accident")
    ax.set(xlabel="time (s)", ylabel="score", ylim=(0, 1), title=str(record["video_id"]))
    ax.legend(fontsize=8)
    return figure or ax.figure


def intervention_plot(original: dict, masked: dict, threshold: float = 0.5):
    """The score with the attended regions visible and blacked out (the attention-intervention experiment)."""
    figure, ax = _figure(figsize=(6, 3))
    t = np.arange(len(original["score"])) / original["fps"]
    ax.plot(t, original["score"], label="original")
    ax.plot(t, masked["score"], label="attended region masked")
    ax.axhline(threshold, color="k", linestyle=":")
    if original["toa"] >= 0:
        ax.axvline(original["toa"] / original["fps"], color="r", linestyle="--", label="accident")
    ax.set(xlabel="time (s)", ylabel="score", ylim=(0, 1), title="attention intervention")
    ax.legend(fontsize=8)
    return figure


def write_overlay_video(record: dict, path: str | Path) -> Path:
    """An MP4: each frame with the fused saliency, the fixations and the score so far along the bottom."""
    frames = []
    n = len(record["score"])
    for t in range(n):
        gt = record["gt_fixation"][t] if record["gt_mask"][t] else None
        image = overlay(record["frames"][t], record["fused"][t], record["fixation"][t], gt)
        height, width = image.shape[:2]
        band = max(12, height // 5)
        points = np.array([(int(k * (width - 1) / max(1, n - 1)), int(height - 2 - s * (band - 4)))
                           for k, s in enumerate(record["score"][: t + 1])], np.int32)
        if len(points) > 1:
            cv2.polylines(image, [points], False, (255, 60, 60), 2, cv2.LINE_AA)
        frames.append(image)
    write_video(path, np.stack(frames), record["fps"])
    return Path(path)
