"""The embedded defaults behind ``gymnasium.make("drive/DashCam-v0")``: tiny synthetic clips made in memory and
an untrained (seeded) light saliency network."""

from __future__ import annotations

from functools import lru_cache

import torch

from ..data import Clip
from ..data.synthetic import SceneConfig, generate_clip
from ..seeding import derive_rng
from ..vision.attention import AttentionObserver, BandCache, BottomUpCache
from ..vision.saliency import build_saliency_model
from .config import EnvConfig

SIZE = (48, 112)  # frame (H, W): divisible by 8, as the saliency networks need
FPS, FRAMES, TOA = 6.0, 24, 18  # 4 s clips at DRIVE's 6 steps per second


@lru_cache(maxsize=1)
def default_dataset() -> tuple[Clip, ...]:
    """Four clips (two positives, two negatives), identical on every machine."""
    cfg = SceneConfig(size=SIZE, observers=2)
    return tuple(
        generate_clip(cfg, derive_rng(0, "default-env", i), FRAMES, FPS, label, TOA if label else None,
                      video_id=f"default/{i:03d}")
        for i, label in enumerate((1, 0, 1, 0))
    )


def default_observer(config: EnvConfig | None = None, device: str = "cpu") -> AttentionObserver:
    """A light saliency network with weights from seed 0 (untrained), wrapped as the environment's observer."""
    config = config or EnvConfig()
    generator_state = torch.random.get_rng_state()
    torch.manual_seed(0)  # the same untrained weights everywhere, without disturbing the caller's stream
    model = build_saliency_model("light")
    torch.random.set_rng_state(generator_state)
    return make_observer(model, config, device)


def make_observer(model: torch.nn.Module, config: EnvConfig, device: str = "cpu") -> AttentionObserver:
    """An observer for ``model`` with the fusion, foveation and cache settings of ``config``."""
    cache = BottomUpCache(config.cache_memory_mb, config.cache_dir) if config.cache_memory_mb > 0 or \
        config.cache_dir else None
    return AttentionObserver(model, fusion=config.fusion, rho=config.rho, margin=config.fusion_margin,
                             sigma=config.foveation_sigma, levels=config.foveation_levels,
                             state_norm=config.state_norm, cache=cache, device=device,
                             channels_last=config.channels_last, pyramid_filters=config.pyramid_filters,
                             foveation_weights=config.foveation_weights, input_norm=config.input_norm,
                             input_mean=config.dataset_mean, input_std=config.dataset_std,
                             band_cache=BandCache(config.band_cache_memory_mb) if config.band_cache_memory_mb > 0
                             else None, autocast_bf16=config.autocast_bf16, compile=config.compile)
