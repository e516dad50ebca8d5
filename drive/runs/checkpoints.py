"""Checkpoints: explicit dicts written atomically, kept to the last K, loaded with ``weights_only=True``."""

from __future__ import annotations

import os
import platform
import re
import subprocess
from pathlib import Path

import torch

import drive

from ..fileio import CheckpointError, load_checkpoint, partial_path

__all__ = ["CheckpointError", "code_version", "keep_last", "load_checkpoint", "machine_info", "save_checkpoint"]


def code_version() -> str:
    """The package version and, in a git checkout, the commit (with ``+dirty`` for uncommitted changes)."""
    root = Path(drive.__file__).resolve().parents[1]
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return f"{drive.__version__}+{commit}{'.dirty' if dirty else ''}"
    except (OSError, subprocess.SubprocessError):
        return drive.__version__


def cpu_name() -> str:
    """The processor's model name (from /proc/cpuinfo on Linux), else what ``platform`` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_info(device: str | torch.device = "cpu") -> dict:
    """Where a result was measured: processor, core count, torch threads and version, and the GPU if used."""
    device = torch.device(device)
    return {"cpu": cpu_name(), "cores": os.cpu_count(), "torch_threads": torch.get_num_threads(),
            "torch": torch.__version__, "python": platform.python_version(), "system": platform.system(),
            "gpu": torch.cuda.get_device_name(device) if device.type == "cuda" else None}


def save_checkpoint(path: str | Path, payload: dict) -> Path:
    """Write ``payload`` to ``path`` via a temporary file and a rename, so a crash never leaves half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = partial_path(path)
    torch.save(payload, tmp)
    os.replace(tmp, path)
    return path


def keep_last(directory: str | Path, pattern: str, keep: int) -> list[Path]:
    """Delete all but the ``keep`` newest files named like ``pattern`` (a regex with one number group)."""
    regex = re.compile(pattern)
    numbered = sorted((int(m.group(1)), p) for p in Path(directory).glob("*") if (m := regex.fullmatch(p.name)))
    removed = [p for _, p in numbered[:-keep]] if keep > 0 else []
    for path in removed:
        path.unlink()
    return removed
