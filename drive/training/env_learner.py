"""What the learners that train in the DashCam environment share (DRIVE's agent, the tabular and the
Stable-Baselines3 learners): the ``drive-train`` config, the preflight they all pass (plus each learner's own
checks), the env-backed workspace (splits, saliency network, observer, batched env) and :func:`score_policy`,
through which every one of them is validated and tested, so their metrics compare."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..agent import AgentConfig
from ..agent.config import VARIANTS
from ..data import DataConfig, ensure_data, open_split
from ..env import BatchDashCamEnv, EnvConfig, make_observer
from ..env.fixation import PRIVILEGED_SOURCES, source_problems
from ..evaluation.dumps import played_dump
from ..evaluation.explanation import explanation_metrics
from ..evaluation.protocols import PROTOCOLS, evaluate
from ..inference.episodes import play_dataset
from ..pretraining.saliency import SALIENCY_LOSSES, SaliencyStage, saliency_model
from ..runs import distributed
from ..runs.distributed import resolve_device
from ..runs.preflight import (
    PreflightError,
    _at_least,
    _choice,
    _with_data,
    autocast_problems,
    device_problems,
    env_problems,
    metric_names,
    saliency_model_problems,
    world_problems,
)
from ..runs.workspace import (
    NonFiniteError,
    ScheduleConfig,
    Workspace,
    latest_epoch_checkpoint,
    limit_clips,
    saved_config,
)
from ..vision.saliency.config import SaliencyModelConfig
from .algo import ALGOS, AlgoConfig

log = logging.getLogger("drive.training")


@dataclass
class LoopConfig(ScheduleConfig):
    """The RL training schedule. An epoch plays about every training clip once (in batches of ``env_batch``)."""

    env_batch: int = 4
    """Clips stepped together by the batched environment."""
    start_steps: int = 256
    """Transitions collected with uniformly random actions before the first update (at most half of the first
    epoch's, so that learning starts in it)."""
    eval_batch: int = 8
    checkpoint_every_updates: int = 0
    """Also write ``agent_update_NNNNNNNN.pt`` (agent, optimizers, RNG states, counters, config) every N updates;
    0: only at epoch ends. Runs resume from the epoch checkpoints."""
    checkpoint_buffer: bool = True
    """Keep the replay buffer in the epoch checkpoints, so that a resumed run continues exactly."""
    check_replicas: bool = False
    """Under torchrun: after every update, check that every process holds a bit-identical agent (an all-gather
    of a checksum of every parameter, target and log alpha; slow, for tests and debugging)."""


@dataclass
class LoggerConfig:
    """Where scalars go (the ``logger`` config group)."""

    tensorboard: bool = True
    """Write TensorBoard event files into ``<run>/tb``."""


@dataclass
class TrainConfig:
    """``drive-train`` (``configs/train.yaml``)."""

    algo: AlgoConfig = field(default_factory=AlgoConfig)

    data: DataConfig = field(default_factory=DataConfig)
    saliency: SaliencyModelConfig = field(default_factory=SaliencyModelConfig)
    pretrain: SaliencyStage = field(default_factory=SaliencyStage)
    env: EnvConfig = field(default_factory=EnvConfig)
    agent: AgentConfig = field(default_factory=AgentConfig)
    train: LoopConfig = field(default_factory=LoopConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    seed: int = 0
    device: str = "auto"
    deterministic: bool = True
    """Deterministic torch kernels: the same seed on CPU gives the same run."""
    resume: str | None = None
    """A run folder to continue from its newest epoch checkpoint (its saved config is used)."""


def latest_checkpoint(run_dir: str | Path, map_location="cpu") -> tuple[Path, dict] | None:
    """The newest intact agent epoch checkpoint of a run and its payload (None when there is none yet)."""
    return latest_epoch_checkpoint(run_dir, "agent", map_location)


def resume_config(run_dir: str | Path, overrides: dict | None = None) -> TrainConfig:
    """The resolved config a ``drive-train`` run was started with, set to resume it, with ``overrides`` (keys
    from :data:`~drive.runs.workspace.RESUMABLE` only) applied; see :func:`saved_config`."""
    return saved_config(TrainConfig, "agent", run_dir, overrides, app="drive-train")


def score_policy(policy, initial_hidden, dataset, observer, cfg) -> tuple[dict, dict]:
    """Play ``policy`` (see :data:`drive.inference.episodes.Policy`) over ``dataset`` and score it under the
    configured protocol: every learner's validation and test go through here, so their metrics compare. The
    metrics also hold the explanation metrics (``explain_*``, :func:`drive.evaluation.explanation.explanation_metrics`)
    of the played split, as its score dump recomputes them."""
    played = _play_shards(policy, initial_hidden, dataset, observer, cfg)
    if played is None:  # another process than rank 0 under torchrun: rank 0 scored every clip
        return distributed.broadcast(None), None
    metrics = evaluate(played["scores"], played["labels"], played["toas"], played["fps"], protocol=cfg.train.protocol,
                       fixations=played["fixations"], gt_fixations=played["gt_fixations"],
                       gt_fixation_mask=played["gt_fixation_mask"])
    metrics["mean_reward"] = float(np.mean(np.concatenate(played["rewards"])))
    metrics.update(explanation_metrics(played_dump(played)))
    return distributed.broadcast(metrics), played


def _play_shards(policy, initial_hidden, dataset, observer, cfg) -> dict | None:
    """:func:`play_dataset` over ``dataset``; under torchrun each process plays every W-th batch of
    ``train.eval_batch`` clips (the batches one process would play) and rank 0 gets them all, in order (None
    elsewhere)."""
    batch, here = cfg.train.eval_batch, distributed.world()
    if not here.distributed:
        return play_dataset(policy, initial_hidden, dataset, observer, cfg.env, batch)
    starts = list(range(0, len(dataset), batch))[here.rank::here.size]
    mine = [(first, play_dataset(policy, initial_hidden, torch.utils.data.Subset(
        dataset, list(range(first, min(first + batch, len(dataset))))), observer, cfg.env, batch)) for first in starts]
    gathered = distributed.gather_to_main(mine)
    if not here.main:
        return None
    parts = [played for _, played in sorted((p for part in gathered for p in part), key=lambda p: p[0])]
    return {key: np.concatenate([p[key] for p in parts]) if isinstance(parts[0][key], np.ndarray)
            else [v for p in parts for v in p[key]] for key in parts[0]}


def clip_lengths(dataset) -> list[int]:
    """Steps per clip of a dataset (or a Subset of one), from its records when it has them (no decoding)."""
    base, indices = dataset, range(len(dataset))
    if isinstance(dataset, torch.utils.data.Subset):
        base, indices = dataset.dataset, dataset.indices
    records = getattr(base, "records", None)
    interval = getattr(base, "frame_interval", 1)
    if records is not None and all(hasattr(records[i], "sampled_indices") for i in indices):
        return [len(records[i].sampled_indices(interval)) for i in indices]
    return [dataset[i].num_frames for i in range(len(dataset))]


def check_train(cfg, learner: type[EnvWorkspace] | None, prepare=None, world_size: int = 1) -> None:
    """Raise :class:`PreflightError` listing every problem of a ``drive-train`` config and its data: what every
    environment learner needs, then the checks of ``learner`` (the workspace class of ``algo.name``; its
    :meth:`~EnvWorkspace.learner_problems`). ``prepare(cfg.data)`` may create the data (see
    :func:`~drive.runs.preflight._with_data`); ``world_size``: the number of torchrun processes the run is split
    over."""

    problems = device_problems(cfg.device)
    problems += env_problems(cfg.env)
    problems += autocast_problems("env.autocast_bf16", cfg.env.autocast_bf16, cfg.device)
    _choice(problems, "algo.name", cfg.algo.name, ALGOS)
    _choice(problems, "agent.variant", cfg.agent.variant, VARIANTS)
    loop = cfg.train
    _choice(problems, "train.protocol", loop.protocol, sorted(PROTOCOLS))
    if loop.protocol in PROTOCOLS and loop.select_metric not in metric_names(loop.protocol):
        problems.append(f"train.select_metric={loop.select_metric!r} is not a metric of the {loop.protocol!r} "
                        f"protocol; it reports {', '.join(sorted(metric_names(loop.protocol)))}")
    for key in ("epochs", "env_batch", "eval_batch", "keep_checkpoints"):
        _at_least(problems, f"train.{key}", getattr(loop, key))
    for key in ("max_train_clips", "max_val_clips", "max_test_clips"):
        _at_least(problems, f"train.{key}", getattr(loop, key))
    _at_least(problems, "train.start_steps", loop.start_steps, 0)
    _at_least(problems, "train.checkpoint_every_updates", loop.checkpoint_every_updates, 0)
    problems += saliency_model_problems(cfg.saliency)
    if not cfg.saliency.checkpoint:
        _choice(problems, "pretrain.loss", cfg.pretrain.loss, SALIENCY_LOSSES)
        _at_least(problems, "pretrain.epochs", cfg.pretrain.epochs)
    if world_size > 1:
        if cfg.algo.name != "sac_drive" or cfg.agent.variant == "reinforce":
            problems.append(f"algo.name={cfg.algo.name}, agent.variant={cfg.agent.variant} runs on one process; "
                            "under torchrun drive-train trains algo=sac_drive with a SAC variant (no REINFORCE)")
        problems += world_problems(world_size, "train.env_batch", loop.env_batch, None, "")
        problems += world_problems(world_size, "agent.batch_size", cfg.agent.batch_size, None, "")
    data, before = cfg.data, len(problems)
    _with_data(problems, data, prepare, {"train": data.train_split, "validation": data.val_split,
                                         "test": data.test_split}, need_both_classes=("validation", "test"))
    if cfg.env.fixation_source in PRIVILEGED_SOURCES and len(problems) == before and Path(data.root).exists():
        # the ground truth the source reads, on each split's first clip (check_splits above refused a split
        # whose extras are there for some clips only)
        firsts = [open_split(data, split, maps=False)[0] for split in (data.train_split, data.val_split,
                                                                         data.test_split)]
        problems += source_problems(cfg.env, firsts)
    if world_size > 1 and len(problems) == before and Path(data.root).exists():  # the splits read
        clips = len(open_split(data, data.train_split, train=True))
        problems += world_problems(world_size, "", None, min(clips, loop.max_train_clips or clips),
                                   "train.max_train_clips or the split")
        if not cfg.saliency.checkpoint:
            problems += world_problems(world_size, "", None, min(clips, cfg.pretrain.max_clips or clips),
                                       "pretrain.max_clips or the split, for the saliency pretraining")
    if learner is not None:
        problems += learner.learner_problems(cfg, problems)
    if problems:
        raise PreflightError(problems)


class EnvWorkspace(Workspace):
    """A learner that trains in the DashCam environment: the preflight, the splits, the saliency network (the
    given checkpoint, or pretrained first), the observer and the batched env over the training clips, and what
    every checkpoint records about them. Subclasses build their learner in :meth:`setup` after
    :meth:`setup_env`, and score through :func:`score_policy`."""

    kind = "agent"

    @classmethod
    def learner_problems(cls, cfg, found: list[str]) -> list[str]:
        """The learner's own checks of a ``drive-train`` config, after the shared ones (``found``: what those
        reported; a check that reads the data runs only when they found nothing)."""
        return []

    def preflight(self) -> None:
        # Seconds; generates the synthetic data first if it is missing (rank 0, before the others check it).
        here = self.world
        if not here.main:
            distributed.barrier()
        check_train(self.cfg, type(self), prepare=ensure_data if here.main else None, world_size=here.size)
        if here.main:
            distributed.barrier()
        self.device = resolve_device(self.cfg.device)

    def setup_env(self, resumed: dict | None, autoreset: bool = True) -> None:
        cfg, device, run_dir = self.cfg, self.device, self.run_dir
        self.splits = {
            # the environment reads frames and fixations, never the attention maps: they are not decoded for it
            "train": limit_clips(open_split(cfg.data, cfg.data.train_split, train=True, maps=False),
                                 cfg.train.max_train_clips),
            "val": limit_clips(open_split(cfg.data, cfg.data.val_split, maps=False), cfg.train.max_val_clips),
            # the test reads them: its fused maps are measured against them (drive.evaluation.explanation)
            "test": limit_clips(open_split(cfg.data, cfg.data.test_split), cfg.train.max_test_clips),
        }
        if resumed is not None:  # the saliency network of the interrupted run, not a new pretraining
            cfg.saliency.checkpoint = resumed["saliency_checkpoint"]
        self.observer = make_observer(saliency_model(cfg, run_dir, device), cfg.env, device)
        # Under torchrun each process steps every W-th training clip, env_batch / W at a time; an epoch is the
        # same number of steps as in one process.
        here, train = self.world, self.splits["train"]
        mine = train if not here.distributed else torch.utils.data.Subset(train, list(range(len(train)))[
            here.rank::here.size])
        self.env = BatchDashCamEnv(mine, self.observer, cfg.env, batch_size=cfg.train.env_batch // here.size,
                                   autoreset=autoreset)
        self.steps_per_epoch = math.ceil(sum(clip_lengths(train)) / cfg.train.env_batch)

    def env_state(self) -> dict:
        """What every checkpoint records about the env side: the saliency network, frame size, step rate."""
        cfg, clip = self.cfg, self.splits["train"][0]
        return {"algo": cfg.algo.name,
                "saliency_checkpoint": cfg.saliency.checkpoint or str(self.run_dir / "saliency" / "checkpoints" /
                                                                      "best.pt"),
                "frame_size": list(clip.size), "step_fps": float(clip.fps), "state_dim": self.env.state_dim}


def check_finite(logs: dict[str, float], update: int) -> None:
    """Raise :class:`NonFiniteError` on a NaN or infinite loss (the training loop adds the last good checkpoint)."""
    bad = {k: v for k, v in logs.items() if not math.isfinite(v)}
    if bad:
        raise NonFiniteError(f"update {update}: non-finite {bad}")


