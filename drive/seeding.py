"""The one seeding helper: every entry point calls :func:`seed_everything` before it builds anything."""

from __future__ import annotations

import os
import random

import numpy as np


def seed_everything(seed: int, deterministic: bool = False) -> np.random.Generator:
    """Seed Python, NumPy and torch (CPU and CUDA) and return a NumPy generator seeded the same way.

    With ``deterministic=True`` torch is asked for deterministic kernels as well (slower on GPU), which is what
    makes two CPU runs with the same seed produce identical numbers.
    """
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    random.seed(seed)
    np.random.seed(seed % 2**32)  # noqa: NPY002  (libraries that still draw from the global stream)
    os.environ["PYTHONHASHSEED"] = str(seed)
    try:
        import torch
    except ImportError:  # the data tools work without torch
        pass
    else:
        torch.manual_seed(seed)
        if deterministic:
            torch.use_deterministic_algorithms(True, warn_only=True)
            torch.backends.cudnn.benchmark = False
            torch.backends.cudnn.deterministic = True
    return np.random.default_rng(seed)


def rng_states() -> dict:
    """The Python, NumPy and torch generator states (CUDA too, once CUDA is in use) as tensors and plain values,
    so a checkpoint holding them loads with ``weights_only=True``; :func:`restore_rng_states` puts them back."""
    import torch

    name, keys, pos, has_gauss, cached = np.random.get_state()  # noqa: NPY002  (the global stream, for resume)
    states = {"python": random.getstate(), "torch": torch.get_rng_state(),
              "numpy": {"name": name, "keys": torch.from_numpy(keys.astype(np.int64)), "pos": int(pos),
                        "has_gauss": int(has_gauss), "cached": float(cached)}}
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        states["cuda"] = torch.cuda.get_rng_state_all()
    return states


def restore_rng_states(states: dict) -> None:
    """Undo :func:`rng_states`. CUDA states are restored when saved and a CUDA device is present."""
    import torch

    random.setstate(states["python"])
    torch.set_rng_state(states["torch"])
    n = states["numpy"]
    np.random.set_state((n["name"], n["keys"].numpy().astype(np.uint32), n["pos"], n["has_gauss"],  # noqa: NPY002
                         n["cached"]))
    if states.get("cuda") is not None and torch.cuda.is_available():
        saved = states["cuda"][: torch.cuda.device_count()]
        torch.cuda.set_rng_state_all([s.cpu() for s in saved])


def derive_rng(seed: int, *keys: int | str) -> np.random.Generator:
    """An independent generator for one item (a clip, a split) of a seeded job.

    The stream depends only on ``seed`` and ``keys``, not on how many items were drawn before, so item 7 of a
    dataset is the same whether 10 or 1000 items are generated.
    """
    words = [seed] + [k if isinstance(k, int) else _stable_hash(k) for k in keys]
    return np.random.default_rng(np.random.SeedSequence(words))


def _stable_hash(text: str) -> int:
    # Python's hash() is salted per process; this one is not.
    value = 2166136261
    for byte in text.encode():
        value = ((value ^ byte) * 16777619) % 2**32
    return value
