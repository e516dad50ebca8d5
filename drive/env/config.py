"""Configuration of the DashCam environment (the schema of ``configs/env/*.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class EnvConfig:
    """Observation, reward and episode settings. Defaults follow the paper; reference quirks are switches."""

    fusion: str = "dynamic"
    """Attention fusion: "dynamic" (rho = min(score, fusion_margin), the paper's DAF), "static" (fixed rho) or
    "bottom_up" (no top-down pass)."""
    rho: float = 0.97
    """Top-down weight of static fusion (the released sac_ae_mlnet config uses 0.97)."""
    fusion_margin: float = 0.5
    """Upper bound of rho under dynamic fusion."""
    state_norm: bool = True
    """L2-normalise each half of the state."""
    foveation_sigma: float | None = None
    """Std of the foveal Gaussian in frame pixels; None = min(H, W) / 6."""
    foveation_levels: int = 5
    """Laplacian pyramid bands of the foveation."""
    score_threshold: float = 0.5
    """An accident is predicted when score >= threshold (the metrics' convention)."""
    strict_threshold: bool = False
    """Use score > threshold instead, as the reference reward does."""
    negative_reward: str = "constant"
    """Anticipation reward on negative clips: "constant" (each correct step earns ``negative_weight``) or
    "reference" (always 0, as the reference computes it: its earliness weight is 0 when toa < 0)."""
    negative_weight: float = 0.25
    """Per-step weight of a correct call on a negative clip; 0.25 is about the mean earliness weight of a
    positive clip whose accident comes 4 s in."""
    fixation_reward: bool = True
    """Add the fixation reward exp(-fixation_scale * d^2) where a ground-truth fixation exists."""
    fixation_scale: float = 10.0
    """Sharpness of the fixation reward; d is measured in coordinates normalised by the frame size."""
    anticipation_weight: float = 1.0
    fixation_weight: float = 1.0
    cache_memory_mb: float = 1024.0
    """Memory for bottom-up maps and features of recently seen clips (0 disables the cache)."""
    cache_dir: str | None = None
    """Optional folder for an on-disk cache of bottom-up results, keyed by model and clip content."""
    channels_last: bool = True
    """Run the saliency network on channels-last (NHWC) memory: faster convolutions, the same maps to ~1e-4."""
