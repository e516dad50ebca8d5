"""How a run reads its data (the ``data`` config group of every app) and the two helpers every app uses: open
a split as configured, and generate a missing synthetic dataset."""

from __future__ import annotations

from dataclasses import dataclass

from .registry import open_dataset
from .synthetic.pipeline import ensure_synthetic


@dataclass
class DataConfig:
    """Which dataset to read and how (the ``data`` config group)."""

    root: str = "data/synthetic/small/dada_small"
    """Dataset root as downloaded or generated."""
    format: str = "dada_small"
    train_split: str = "training"
    val_split: str = "validation"
    test_split: str | None = "testing"
    """Scored once at the end with the checkpoint chosen on validation (None: skip)."""
    frame_interval: int = 5
    """Keep every n-th source frame (DRIVE: 5, i.e. 6 steps per second at 30 fps)."""
    transform: str = "none"
    """"none", "resize" or "letterbox" (DRIVE's 480x640 padding for DADA frames)."""
    size: list[int] | None = None
    """(H, W) for resize/letterbox; H and W must be multiples of 8 for the saliency networks."""
    maps: str = "salmap"
    """dada_small only: "salmap" or "focus" videos as saliency targets."""
    data_aug: bool = False
    """dada_small only: keep repeated list rows as temporal crops (training split only)."""
    synthetic_preset: str | None = "small"
    """If ``root`` does not exist, generate this synthetic preset into its parent folder first (None: never). The
    parent must be absent, empty or hold this preset's generated dataset; anything else is an error."""



def ensure_data(cfg: DataConfig) -> None:
    """Generate the synthetic dataset the config points at when it is missing (and a preset is named); never
    into a folder that holds anything else (see :func:`drive.data.synthetic.pipeline.ensure_synthetic`)."""
    ensure_synthetic(cfg.root, cfg.synthetic_preset)


def open_split(cfg: DataConfig, split: str, train: bool = False, maps: bool = True):
    """The split's dataset; ``maps=False`` leaves the attention maps unread (``Clip.saliency`` None), for the
    consumers that never look at them (the RL environment reads frames and fixations only)."""
    options = {}
    if cfg.format == "dada_small":
        options = {"saliency": cfg.maps if maps else None, "data_aug": cfg.data_aug and train}
    return open_dataset(cfg.root, cfg.format, split, frame_interval=cfg.frame_interval,
                        transform=cfg.transform if cfg.transform != "none" else None, size=cfg.size, **options)
