"""``drive-train``: saliency model -> RL training over the training clips -> validation every epoch -> the best
checkpoint chosen on validation (never test) -> one test evaluation -> a results summary (JSON and markdown).

:class:`RLWorkspace` supplies what RL training does to the run skeleton every learner shares
(:class:`drive.training.workspace.Workspace`): how it builds the env and the agent, collects and updates for an
epoch, scores a split and what its checkpoints hold.

TensorBoard keys: ``loss/*`` and ``train/alpha`` from the agent's updates, ``train/reward`` (mean per step of
collected transitions), ``val/<metric>`` per epoch, ``test/<metric>`` once.

Under torchrun (``algo=sac_drive``, SAC variants) each of the W processes steps its own batched env over every
W-th training clip with ``train.env_batch / W`` slots and keeps its own replay buffer, from which it samples
``agent.batch_size / W`` transitions per update: ``env_batch`` and ``batch_size`` stay the run's totals. Before
every optimizer step (critic, policy, temperature, autoencoder) the gradients are averaged over the processes
(:func:`drive.training.distributed.average_gradients`, an optimizer step pre-hook), so the agents stay identical;
``train.check_replicas`` verifies it after every update. Validation and test are played in shards and scored on
rank 0 over every clip in order; rank 0 alone logs and writes.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ..agent import AgentConfig, ReplayBuffer, build_agent
from ..env import BatchDashCamEnv, EnvConfig, make_observer
from ..evaluation.protocols import evaluate
from . import distributed
from .algo import ALGOS, SB3_CLASSES, AlgoConfig
from .checkpoints import keep_last, save_checkpoint
from .episodes import play_dataset
from .preflight import check_train
from .rollout import NonFiniteError, collect_step, start
from .saliency import (
    DataConfig,
    SaliencyModelConfig,
    SaliencyTrainConfig,
    ensure_data,
    open_split,
    resolve_device,
    train_saliency,
)
from .saliency import build_model as build_saliency
from .workspace import ScheduleConfig, Workspace, latest_epoch_checkpoint, limit_clips, saved_config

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
class SaliencyStage:
    """Pretraining of the saliency network when ``saliency.checkpoint`` is not given."""

    epochs: int = 2
    max_clips: int | None = None
    loss: str = "kld_cc"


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


def saliency_model(cfg: TrainConfig, run_dir: Path, device):
    """The configured saliency checkpoint, or a network pretrained now on the training data's maps."""
    if cfg.saliency.checkpoint:
        return build_saliency(cfg.saliency).to(device)
    stage = SaliencyTrainConfig(data=cfg.data, saliency=cfg.saliency, seed=cfg.seed, device=str(device),
                                epochs=cfg.pretrain.epochs, loss=cfg.pretrain.loss,
                                max_train_clips=cfg.pretrain.max_clips, max_val_clips=cfg.pretrain.max_clips)
    stage.data = DataConfig(**{**asdict(cfg.data), "test_split": None})
    summary = train_saliency(stage, run_dir / "saliency", resume=bool(cfg.resume), preflight=False)
    log.info("saliency network pretrained: val CC %.3f", summary["best"]["val"]["cc"])
    return build_saliency(SaliencyModelConfig(checkpoint=summary["best_checkpoint"])).to(device)


def latest_checkpoint(run_dir: str | Path, map_location="cpu") -> tuple[Path, dict] | None:
    """The newest intact agent epoch checkpoint of a run and its payload (None when there is none yet)."""
    return latest_epoch_checkpoint(run_dir, "agent", map_location)


def resume_config(run_dir: str | Path, overrides: dict | None = None) -> TrainConfig:
    """The resolved config a ``drive-train`` run was started with, set to resume it, with ``overrides`` (keys
    from :data:`~drive.training.workspace.RESUMABLE` only) applied; see :func:`saved_config`."""
    return saved_config(TrainConfig, "agent", run_dir, overrides, app="drive-train")


def score(agent, dataset, observer, cfg: TrainConfig) -> tuple[dict, dict]:
    """Deterministic play of a SAC or REINFORCE agent over ``dataset`` and its metrics under the configured
    protocol."""

    def policy(obs, hidden):
        return agent.act(obs, hidden, deterministic=True)[:2] if cfg.agent.variant != "reinforce" else \
            _reinforce_policy(agent, obs, hidden)

    return score_policy(policy, agent.initial_hidden, dataset, observer, cfg)


def score_policy(policy, initial_hidden, dataset, observer, cfg) -> tuple[dict, dict]:
    """Play ``policy`` (see :data:`drive.training.episodes.Policy`) over ``dataset`` and score it under the
    configured protocol: every learner's validation and test go through here, so their metrics compare."""
    played = _play_shards(policy, initial_hidden, dataset, observer, cfg)
    if played is None:  # another process than rank 0 under torchrun: rank 0 scored every clip
        return distributed.broadcast(None), None
    metrics = evaluate(played["scores"], played["labels"], played["toas"], played["fps"], protocol=cfg.train.protocol,
                       fixations=played["fixations"], gt_fixations=played["gt_fixations"],
                       gt_fixation_mask=played["gt_fixation_mask"])
    metrics["mean_reward"] = float(np.mean(np.concatenate(played["rewards"])))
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


def _reinforce_policy(agent, obs, hidden):
    action, _, new_hidden = agent.act(obs, hidden, deterministic=True)
    return action, new_hidden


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


class EnvWorkspace(Workspace):
    """A learner that trains in the DashCam environment: the preflight, the splits, the saliency network (the
    given checkpoint, or pretrained first), the observer and the batched env over the training clips, and what
    every checkpoint records about them. Subclasses build their learner in :meth:`setup` after
    :meth:`setup_env`, and score through :func:`score_policy`."""

    kind = "agent"

    def preflight(self) -> None:
        # Seconds; generates the synthetic data first if it is missing (rank 0, before the others check it).
        here = self.world
        if not here.main:
            distributed.barrier()
        check_train(self.cfg, prepare=ensure_data if here.main else None, world_size=here.size)
        if here.main:
            distributed.barrier()
        self.device = resolve_device(self.cfg.device)

    def setup_env(self, resumed: dict | None, autoreset: bool = True) -> None:
        cfg, device, run_dir = self.cfg, self.device, self.run_dir
        self.splits = {
            # the environment reads frames and fixations, never the attention maps: they are not decoded
            "train": limit_clips(open_split(cfg.data, cfg.data.train_split, train=True, maps=False),
                                 cfg.train.max_train_clips),
            "val": limit_clips(open_split(cfg.data, cfg.data.val_split, maps=False), cfg.train.max_val_clips),
            "test": limit_clips(open_split(cfg.data, cfg.data.test_split, maps=False), cfg.train.max_test_clips),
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


class RLWorkspace(EnvWorkspace):
    """``drive-train`` with ``algo=sac_drive`` (the default): DRIVE's agent (SAC and its variants with a replay
    buffer, or REINFORCE on whole episodes) in the batched env."""

    def setup(self, resumed: dict | None) -> None:
        cfg, device = self.cfg, self.device
        self.setup_env(resumed, autoreset=cfg.agent.variant != "reinforce")  # REINFORCE plays whole episodes
        self.agent = agent = build_agent(cfg.agent, self.env.state_dim, -np.ones(3), np.ones(3), device=device)
        here, seed = self.world, cfg.seed
        if here.distributed:
            # Every process built the same agent (same seed); from here on each draws its own actions, batches
            # and clip order, and every optimizer step first averages the gradients over the processes.
            seed = cfg.seed + 1_000_003 * here.rank
            torch.manual_seed(seed)
            for optimizer in agent.optimizers().values():
                optimizer.register_step_pre_hook(_average_gradients)
        if self.writer is not None:
            self.writer.add_text("config", f"```\n{json.dumps(asdict(cfg), indent=2)}\n```")
            self.writer.add_scalar("model/agent_parameters", sum(p.numel() for p in agent.parameters()))
        self.buffer = None
        if cfg.agent.variant != "reinforce":
            self.buffer = ReplayBuffer(
                cfg.agent.replay_size, self.env.state_dim, 3, cfg.agent.hidden_size if agent.recurrent else 0,
                device=cfg.agent.buffer_device, memory_limit_mb=cfg.agent.buffer_memory_mb,
                generator=torch.Generator(device=cfg.agent.buffer_device).manual_seed(seed))
        self.rollout = start(self.env, agent, seed=seed) if self.buffer is not None else None
        self.transitions = 0
        # Learning starts within the first epoch even on a tiny dataset: at most half its transitions are random
        # (counted per process: each collects its share of them).
        self.warmup = math.ceil(min(cfg.train.start_steps, self.steps_per_epoch * cfg.train.env_batch // 2)
                                / here.size)
        if resumed is not None:
            agent.restore(resumed["agent"])
            if self.buffer is not None:
                self._restore_loop(resumed["loop"])

    def _restore_loop(self, state: dict) -> None:
        self.env.restore(state["env"])
        hidden = state["hidden"]
        self.rollout = type(self.rollout)(state["obs"].numpy(), None if hidden is None else
                                          tuple(h.to(self.agent.device) for h in hidden), {})
        self.transitions = state["transitions"]
        if state["buffer"] is not None:
            self.buffer.load_state_dict(state["buffer"])
        else:  # train.checkpoint_buffer=false: refill through a new warm-up
            self.warmup = self.transitions + self.warmup
            log.warning("the checkpoint holds no replay buffer (train.checkpoint_buffer=false): it refills "
                        "through a new warm-up of random actions, so this run will not end with the numbers "
                        "of an uninterrupted one")

    def train_epoch(self, epoch: int) -> dict:
        cfg, here = self.cfg, self.world
        check = self._check_replicas if cfg.train.check_replicas and here.distributed else None
        if self.buffer is not None:
            self.rollout, self.transitions, reward = sac_steps(
                cfg, self.env, self.agent, self.buffer, self.rollout, self.transitions, self.steps_per_epoch,
                self.warmup, self.writer, partial(self._snapshot, epoch), batch_size=cfg.agent.batch_size // here.size,
                after_update=check, progress=here.main)
            if here.distributed:
                reward = distributed.all_sum([reward])[0] / here.size  # the mean over the processes' steps
        else:
            reward = _reinforce_epoch(cfg, self.env, self.agent, self.splits["train"], self.writer)
        numbers = {"train_reward": reward, "updates": self.agent.updates}
        if self.buffer is not None:  # transitions collected so far, over every process
            numbers["env_steps"] = self.transitions * here.size
        if check is not None:
            numbers["replica_checks"] = self.replica_checks
        return numbers

    replica_checks = 0
    """Updates after which train.check_replicas found every process's agent bit-identical."""

    def _check_replicas(self) -> None:
        distributed.assert_replicas_equal(self.agent.state_dict().values(), f"agents after update "
                                          f"{self.agent.updates}")
        self.replica_checks += 1

    def _snapshot(self, epoch: int, updates: int) -> None:
        """An agent-only checkpoint every ``train.checkpoint_every_updates`` updates (not resumable)."""
        if not self.world.main:
            return
        save_checkpoint(self.ckpt_dir / f"agent_update_{updates:08d}.pt",
                        {**self.checkpoint_base(epoch), "updates": updates})
        keep_last(self.ckpt_dir, r"agent_update_(\d+)\.pt", self.cfg.train.keep_checkpoints)

    def score(self, split: str) -> tuple[dict, dict]:
        return score(self.agent, self.splits[split], self.observer, self.cfg)

    def model_state(self, epoch: int) -> dict:
        return {"agent": self.agent.checkpoint(), **self.env_state()}

    def loop_state(self) -> dict | None:
        if self.buffer is None:
            return None
        rollout = self.rollout
        return {"env": self.env.snapshot(), "obs": torch.from_numpy(rollout.obs), "transitions": self.transitions,
                "hidden": None if rollout.hidden is None else tuple(h.cpu() for h in rollout.hidden),
                "buffer": self.buffer.state_dict() if self.cfg.train.checkpoint_buffer else None}

    def load_model(self, payload: dict) -> None:
        self.agent.restore(payload["agent"])


def train(cfg: TrainConfig, run_dir: str | Path, writer=None) -> dict:
    """Train, validate every epoch, keep the checkpoint best on validation, test it once; return the summary.

    Before any compute the preflight checks the config and the data (every problem at once). With
    ``cfg.resume`` the run continues from its newest intact epoch checkpoint, or, if it was killed before its
    first epoch ended, from its saliency pretraining's last checkpoint.
    """
    return workspace_class(cfg.algo.name)(cfg, run_dir, writer).run()


def workspace_class(algo: str) -> type[EnvWorkspace]:
    """The run-skeleton learner of ``algo.name`` (one of :data:`ALGOS`)."""
    if algo == "sac_drive":
        return RLWorkspace
    if algo in ("q_learning", "sarsa"):
        from .tabular import TabularWorkspace

        return TabularWorkspace
    if algo in SB3_CLASSES:
        from .sb3 import SB3Workspace

        return SB3Workspace
    from .preflight import PreflightError

    raise PreflightError([f"algo.name={algo!r} is unknown; choose one of {', '.join(ALGOS)}"])


def sac_steps(cfg, env, agent, buffer, rollout, transitions, steps, warmup, writer=None, snapshot=None,
              progress: bool = True, batch_size: int | None = None, after_update=None):
    """``steps`` batched env steps of SAC training: collect, then ``updates_per_step`` updates per step once the
    warm-up (``warmup`` random transitions) is over and the buffer holds a batch (``batch_size``, by default
    ``agent.batch_size``). Returns the rollout state, the transition count and the mean step reward. The
    training loop runs its epochs through this, and so does the end-to-end throughput benchmark. ``after_update``
    (no arguments) runs after every update."""
    batch_size = batch_size or cfg.agent.batch_size
    rewards = []
    for _ in tqdm(range(steps), desc="steps", unit="step", leave=False, disable=not progress):
        explore = transitions < warmup
        rollout, info = collect_step(env, agent, buffer, rollout, random_actions=explore)
        transitions += env.batch_size
        rewards.append(float(np.mean(info["reward"])))  # the weighted reward the agent learns from
        if not explore and len(buffer) >= batch_size:
            for _ in range(cfg.agent.updates_per_step):
                logs = agent.update(buffer.sample(batch_size))
                check_finite(logs, agent.updates)
                if after_update is not None:
                    after_update()
                every = cfg.train.checkpoint_every_updates
                if every > 0 and agent.updates % every == 0 and snapshot is not None:
                    snapshot(agent.updates)
            if writer is not None and agent.updates % 20 == 0:
                for key, value in logs.items():
                    writer.add_scalar(key, value, agent.updates)
                writer.add_scalar("train/reward", rewards[-1], agent.updates)
    return rollout, transitions, float(np.mean(rewards))


def _reinforce_epoch(cfg, env, agent, dataset, writer) -> float:
    """One pass of complete episodes, ``env_batch`` clips at a time, one policy-gradient update each. Clips of
    different lengths play to their own ends: a slot whose clip has ended is masked out of the update."""
    order = torch.randperm(len(dataset)).numpy()  # seeded by seed_everything
    returns = []
    keys = ("obs", "u", "reward", "label", "time", "toa", "gt_fixation", "gt_fixation_mask", "fixation_scale", "mask")
    for first in range(0, len(order) - cfg.train.env_batch + 1, cfg.train.env_batch):
        obs, info = env.reset(indices=order[first:first + cfg.train.env_batch])
        hidden = agent.initial_hidden(env.batch_size)
        episode = {k: [] for k in keys}
        for _ in range(max(e.length for e in env.episodes)):
            action, u, hidden = agent.act(obs, hidden)
            next_obs, reward, _, _, step_info = env.step(action)
            if not np.isfinite(reward).all():
                raise NonFiniteError(f"non-finite reward {reward.tolist()} from clips {step_info['video_id']}")
            for key, value in (("obs", obs), ("u", u), ("reward", reward), ("label", step_info["label"]),
                               ("time", step_info["time"]), ("toa", step_info["toa_time"]),
                               ("gt_fixation", step_info["gt_fixation_action"]),
                               ("gt_fixation_mask", step_info["gt_fixation_mask"]),
                               ("fixation_scale", step_info["fixation_scale"]), ("mask", step_info["active"])):
                episode[key].append(value)
            obs = next_obs
        logs = agent.update({k: np.stack(v) for k, v in episode.items()})
        check_finite(logs, agent.updates)
        returns.append(logs["train/return"])
        if writer is not None:
            for key, value in logs.items():
                writer.add_scalar(key, value, agent.updates)
    return float(np.mean(returns)) if returns else float("nan")


def _average_gradients(optimizer, args, kwargs) -> None:
    """Optimizer step pre-hook: the gradients of the optimizer's parameters, averaged over the processes."""
    distributed.average_gradients(p for group in optimizer.param_groups for p in group["params"])


def check_finite(logs: dict[str, float], update: int) -> None:
    """Raise :class:`NonFiniteError` on a NaN or infinite loss (the training loop adds the last good checkpoint)."""
    bad = {k: v for k, v in logs.items() if not math.isfinite(v)}
    if bad:
        raise NonFiniteError(f"update {update}: non-finite {bad}")


