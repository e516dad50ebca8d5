"""Preflight: everything a training run will need, checked in seconds before any compute, every problem at once.

A run that would fail after an hour of saliency pretraining (a mistyped protocol, a selection metric the
protocol does not report, a validation split with one class, clips of two sizes in one batch) fails here
instead, with one line per problem naming the key or file.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import torch

from ..data.base import VideoClipDataset
from ..data.registry import FORMATS
from ..data.transforms import TRANSFORMS
from ..data.validate import check_splits, extras_of, partial_extras
from ..env.config import EnvConfig
from ..env.fixation import source_problems
from ..vision.attention import FUSIONS
from ..vision.saliency import SALIENCY_MODELS

NEGATIVE_REWARDS = ("constant", "reference")
MAPS = ("salmap", "focus")


class PreflightError(ValueError):
    """The run's config or data has problems; ``problems`` lists them, one line each."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"{len(self.problems)} problem(s) found before any work started:\n{lines}")


def _choice(problems: list[str], key: str, value, choices) -> None:
    if value not in choices:
        problems.append(f"{key}={value!r} is unknown; choose one of {', '.join(map(str, choices))}")


def _at_least(problems: list[str], key: str, value, low: int = 1) -> None:
    if value is not None and value < low:
        problems.append(f"{key}={value} must be >= {low}")


@cache
def metric_names(protocol: str) -> frozenset[str]:
    """The metric keys ``protocol`` reports (from a two-clip dump: the keys do not depend on the data)."""
    from ..evaluation.protocols import evaluate

    scores = [np.array([0.1, 0.9, 0.8]), np.array([0.2, 0.3, 0.1])]
    metrics = evaluate(scores, np.array([1, 0]), np.array([2, -1]), np.array([1.0, 1.0]), protocol=protocol)
    return frozenset(k for k, v in metrics.items() if isinstance(v, float))  # not the counts or the name


def device_problems(name: str) -> list[str]:
    if name == "auto":
        return []
    try:
        device = torch.device(name)
    except RuntimeError as err:
        return [f"device={name!r} is not a device name ({err}); use auto, cpu or cuda[:N]"]
    if device.type == "cuda" and not torch.cuda.is_available():
        return [f"device={name!r}, but this machine has no CUDA device; use device=cpu or device=auto"]
    if device.type == "cuda" and device.index is not None and device.index >= torch.cuda.device_count():
        return [f"device={name!r}, but this machine has {torch.cuda.device_count()} CUDA device(s)"]
    return []


def autocast_problems(key: str, enabled: bool, device: str) -> list[str]:
    """bfloat16 autocast is a CUDA switch: refused where the run's device is the CPU."""
    if not enabled or device_problems(device):
        return []
    resolved = "cuda" if device == "auto" and torch.cuda.is_available() else device
    if torch.device("cpu" if resolved == "auto" else resolved).type != "cuda":
        return [f"{key}=true runs the saliency network in bfloat16 on CUDA; device={device} is the CPU here "
                f"(leave it off on the CPU)"]
    return []


def data_config_problems(data) -> list[str]:
    """The ``data`` config group's own values (no file is read)."""
    problems: list[str] = []
    _choice(problems, "data.format", data.format, sorted(FORMATS))
    _choice(problems, "data.transform", data.transform, TRANSFORMS)
    _choice(problems, "data.maps", data.maps, MAPS)
    _at_least(problems, "data.frame_interval", data.frame_interval)
    if data.transform in ("resize", "letterbox"):
        if data.size is None or len(data.size) != 2 or min(data.size) <= 0:
            problems.append(f"data.transform={data.transform} needs data.size=[H,W], got {data.size}")
        elif data.size[0] % 8 or data.size[1] % 8:
            problems.append(f"data.size={list(data.size)}: the saliency networks need H and W multiples of 8")
    return problems


def data_problems(data, roles: dict[str, str | None], need_both_classes: tuple[str, ...] = ()) -> list[str]:
    """The splits the run reads (``roles``: role -> split name), once the ``data`` group's values are sound; the
    roles in ``need_both_classes`` must hold positives and negatives (AUC and AP need both)."""
    problems = data_config_problems(data)
    if problems:  # the reader cannot be configured: checking the splits would only repeat these
        return problems
    splits = {role: name for role, name in roles.items() if name}
    options = {"transform": data.transform, "size": data.size}
    if data.format == "dada_small":
        options["saliency"] = data.maps
    problems += check_splits(data.root, data.format, splits, frame_interval=data.frame_interval,
                             need_both_classes=tuple(r for r in need_both_classes if r in splits), **options)
    return problems


def saliency_model_problems(saliency, needs_maps: bool = True) -> list[str]:
    problems: list[str] = []
    if saliency.checkpoint:
        path = Path(saliency.checkpoint)
        if not path.is_file():
            problems.append(f"saliency.checkpoint={path}: no such file")
        else:
            problems += _checkpoint_kind(path, "saliency", "saliency.checkpoint")
        return problems
    _choice(problems, "saliency.name", saliency.name, sorted(SALIENCY_MODELS))
    if saliency.vgg16_weights and not Path(saliency.vgg16_weights).is_file():
        problems.append(f"saliency.vgg16_weights={saliency.vgg16_weights}: no such file")
    if saliency.vgg16_weights and saliency.name != "mlnet":
        problems.append(f"saliency.vgg16_weights is set but saliency.name={saliency.name!r}: only mlnet uses it")
    return problems


def _checkpoint_kind(path: Path, kind: str, key: str) -> list[str]:
    from .checkpoints import CheckpointError, load_checkpoint

    try:
        payload = load_checkpoint(path)
    except CheckpointError as err:
        return [f"{key}: {err}"]
    if payload.get("kind") != kind:
        return [f"{key}={path} is {payload.get('kind', 'an unknown kind of')!s} checkpoint, not a {kind} checkpoint"]
    return []


def env_problems(env: EnvConfig) -> list[str]:
    problems: list[str] = []
    _choice(problems, "env.fusion", env.fusion, FUSIONS)
    _choice(problems, "env.negative_reward", env.negative_reward, NEGATIVE_REWARDS)
    if not 0 <= env.rho <= 1:
        problems.append(f"env.rho={env.rho} must lie in [0, 1]")
    if env.foveation_levels < 1:
        problems.append(f"env.foveation_levels={env.foveation_levels} must be >= 1")
    if env.cache_memory_mb < 0:
        problems.append(f"env.cache_memory_mb={env.cache_memory_mb} must be >= 0")
    if env.cache_dir and Path(env.cache_dir).exists() and not Path(env.cache_dir).is_dir():
        problems.append(f"env.cache_dir={env.cache_dir} is a file; give a folder for the bottom-up cache")
    if env.earliness_horizon is not None and not env.earliness_horizon > 0:
        problems.append(f"env.earliness_horizon={env.earliness_horizon} must be > 0 seconds (null: the paper's)")
    if not env.information_weight >= 0:
        problems.append(f"env.information_weight={env.information_weight} must be >= 0 (0 leaves the information "
                        "reward out)")
    problems += source_problems(env)  # env.fixation_source and its walk step
    return problems


def _with_data(problems: list[str], data, prepare, roles: dict, need_both_classes: tuple[str, ...] = ()) -> None:
    """Add the data's problems; ``prepare(data)`` (generating a missing synthetic dataset) runs only when the
    config itself is sound, so a typo never costs a generation first."""
    if prepare is not None:
        if problems and not Path(data.root).exists():
            problems += data_config_problems(data)
            return
        if not problems and not data_config_problems(data):
            prepare(data)
    problems += data_problems(data, roles, need_both_classes)


def world_problems(world_size: int, batch_key: str, batch: int | None, clips: int | None, clips_key: str) -> list[str]:
    """What keeps a run from splitting over ``world_size`` processes: a global batch (``batch_key``) that does not
    divide among them, or fewer training clips (``clips``) than processes (a process would have none)."""
    problems: list[str] = []
    if world_size <= 1:
        return problems
    if batch is not None and batch % world_size:
        problems.append(f"{batch_key}={batch} does not divide among {world_size} processes (torchrun's world "
                        f"size); use a multiple of {world_size}")
    if clips is not None and clips < world_size:
        problems.append(f"{world_size} processes but the training split has {clips} clip(s) ({clips_key}): every "
                        "process needs at least one; use fewer processes")
    return problems


def oracle_problems(data, split: str, names: list[str]) -> list[str]:
    """What keeps the privileged baselines ``names`` from scoring ``split``: the TTC ``oracle`` needs every
    clip's ``risk/`` file (see :func:`risk_problems`), the event oracles the clips' synthetic events (checked on
    the split's first clip, and every clip's file is there: a split that has them for some clips only is
    refused)."""
    problems = risk_problems(data, split) if "oracle" in names else []
    events = [n for n in names if n != "oracle"]
    if events:
        from ..data import open_split

        dataset = open_split(data, split)
        clip = dataset[0]
        if "onset" not in clip.meta:
            problems.append(f"{data.root} [{split}]: {', '.join(events)} need(s) the clips' events files (synthetic "
                            f"data only); clip {clip.video_id} has none")
        elif isinstance(dataset, VideoClipDataset):
            problems += partial_extras({"events": extras_of(dataset)["events"]}, f"split {split!r}")
    return problems


def risk_problems(data, split: str) -> list[str]:
    """What keeps the ``oracle`` baseline from scoring ``split``: clips without their ``risk/`` file (only the
    synthetic generator writes them), checked from the list alone, before any clip is played."""
    from ..data import open_split

    try:
        dataset = open_split(data, split)
    except (ValueError, OSError) as err:
        return [str(err)]
    paths = [getattr(dataset, "risk_path", lambda r: None)(r) for r in getattr(dataset, "records", [])]
    missing = [r.video_id for r, p in zip(dataset.records, paths, strict=True) if p is None or not p.is_file()]
    if missing:
        return [f"{data.root} [{split}]: the oracle baseline needs each clip's risk/ file (synthetic data only); "
                f"{len(missing)} of {len(paths)} clips have none, e.g. {', '.join(missing[:3])}"]
    return []
