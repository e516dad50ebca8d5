"""``drive-cache build``: every clip's bottom-up maps and features, computed ahead of training into the on-disk
cache the environment reads (``env.cache_dir``), sharded over processes.

The entries are those the environment writes itself when it meets a clip (see
:class:`drive.vision.attention.BottomUpCache`: one file per clip, keyed by the clip's frames and the network's
fingerprint, with a CRC-32 per tensor, written atomically), so a run with the same ``data``, ``saliency`` and
``env`` settings finds every clip there. The clips of the named splits are one list; shard i of n takes every
n-th clip from the i-th (``shard=i num_shards=n``, for joblib or submitit launchers), or, under torchrun, each
process takes its rank's shard. An entry already there and intact is kept; a missing, half-written or damaged one
is computed and written.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from ..data import DataConfig, open_split
from ..env import EnvConfig, make_observer
from ..fileio import atomic_write_text, writable_folder_problem
from ..runs import distributed
from ..runs.distributed import resolve_device
from ..runs.preflight import (
    PreflightError,
    autocast_problems,
    data_problems,
    device_problems,
    env_problems,
    saliency_model_problems,
)
from ..vision.attention import frames_key
from ..vision.saliency.config import SaliencyModelConfig, build_model

log = logging.getLogger("drive.precompute.cache")


@dataclass
class CacheBuildConfig:
    """``drive-cache build`` (``configs/cache.yaml``)."""

    data: DataConfig = field(default_factory=DataConfig)
    saliency: SaliencyModelConfig = field(default_factory=SaliencyModelConfig)
    """``saliency.checkpoint``: the network the runs reading the cache will use (required)."""
    env: EnvConfig = field(default_factory=EnvConfig)
    """``env.cache_dir`` is where the entries go (required); the layout and input settings make the key."""
    splits: list[str] | None = None
    """Splits to precompute; None: ``data.train_split``, ``data.val_split`` and ``data.test_split``."""
    shard: int | None = None
    """This job's shard (0 ... num_shards - 1); None: one job, or the torchrun rank."""
    num_shards: int | None = None
    device: str = "auto"


def cache_splits(cfg: CacheBuildConfig) -> list[str]:
    if cfg.splits is not None:
        return list(cfg.splits)
    return [s for s in (cfg.data.train_split, cfg.data.val_split, cfg.data.test_split) if s]


def check_cache_build(cfg: CacheBuildConfig, world_size: int = 1) -> dict:
    """Raise :class:`PreflightError` listing every problem of a ``drive-cache build`` config and its data; return
    the splits it opened (name -> dataset, without maps), for the build to use."""
    problems = device_problems(cfg.device) + env_problems(cfg.env)
    problems += autocast_problems("env.autocast_bf16", cfg.env.autocast_bf16, cfg.device)
    if not cfg.saliency.checkpoint:
        problems.append("saliency.checkpoint is not set: the cache holds one network's maps; give the checkpoint "
                        "the runs reading it will use")
    problems += saliency_model_problems(cfg.saliency)
    if not cfg.env.cache_dir:
        problems.append("env.cache_dir is not set: where should the entries go?")
    elif Path(cfg.env.cache_dir).is_dir() or not Path(cfg.env.cache_dir).exists():  # a file: env_problems says so
        if problem := writable_folder_problem(cfg.env.cache_dir, "env.cache_dir"):
            problems.append(f"{problem}; drive-cache build writes its entries there")
    if (cfg.shard is None) != (cfg.num_shards is None):
        problems.append("shard and num_shards go together (shard=i num_shards=n, 0 <= i < n)")
    elif cfg.num_shards is not None:
        if cfg.num_shards < 1 or not 0 <= cfg.shard < cfg.num_shards:
            problems.append(f"shard={cfg.shard} num_shards={cfg.num_shards}: need 0 <= shard < num_shards")
        if world_size > 1:
            problems.append(f"shard={cfg.shard} under torchrun ({world_size} processes): the ranks are the shards; "
                            "give one or the other")
    splits = cache_splits(cfg)
    before = len(problems)
    problems += data_problems(cfg.data, {name: name for name in splits})
    datasets = {}
    if len(problems) == before:
        datasets = {name: open_split(cfg.data, name, train=name == cfg.data.train_split, maps=False)
                    for name in splits}
        clips = sum(len(dataset) for dataset in datasets.values())
        shards = cfg.num_shards or world_size
        if shards > clips:
            problems.append(f"{shards} shards but the splits {', '.join(splits)} hold {clips} clip(s): every shard "
                            "needs at least one")
    if problems:
        raise PreflightError(problems)
    return datasets


def build_cache(cfg: CacheBuildConfig) -> dict:
    """Compute this shard's missing or damaged entries; returns the counts (over every process under torchrun):
    ``clips`` (of this build), ``computed`` (written now, damaged ones included), ``kept`` (already intact) and
    ``damaged`` (found unreadable or not matching their checksums, rewritten)."""
    here = distributed.world()
    datasets = check_cache_build(cfg, here.size)  # the splits are opened once, for the checks and the build
    shard, shards = (cfg.shard, cfg.num_shards) if cfg.num_shards else (here.rank, here.size)
    device = resolve_device(cfg.device)
    env = dataclasses.replace(cfg.env, cache_memory_mb=0.0, band_cache_memory_mb=0.0)  # the folder alone
    observer = make_observer(build_model(cfg.saliency), env, device)
    cache, observer.cache = observer.cache, None  # compute with the observer, write through the cache
    items = [(name, i) for name, dataset in datasets.items() for i in range(len(dataset))]
    counts = {"clips": 0, "computed": 0, "kept": 0, "damaged": 0}
    for name, i in tqdm(items[shard::shards], desc=f"cache shard {shard}/{shards}", unit="clip"):
        frames = datasets[name][i].frames
        key = frames_key(frames, observer.fingerprint)
        counts["clips"] += 1
        if cache.read(key) is not None:
            counts["kept"] += 1
            continue
        cache.put(key, observer.bottom_up(frames))
        counts["computed"] += 1
    counts["damaged"] = cache.rejected
    totals = dict(zip(counts, (int(v) for v in distributed.all_sum(list(counts.values()))), strict=True))
    return {"directory": str(Path(cfg.env.cache_dir)), "fingerprint": observer.fingerprint, "shard": shard,
            "num_shards": shards, "this_shard": counts, "total": totals if here.distributed else None}


def write_summary(run_dir: str | Path, summary: dict) -> Path:
    path = Path(run_dir) / "cache.json"
    atomic_write_text(path, json.dumps(summary, indent=2))
    return path
