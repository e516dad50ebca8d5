"""``drive-train``: saliency model -> RL training over the training clips -> validation every epoch -> the best
checkpoint chosen on validation (never test) -> one test evaluation -> a results summary (JSON and markdown).

TensorBoard keys: ``loss/*`` and ``train/alpha`` from the agent's updates, ``train/reward`` (mean per step of
collected transitions), ``val/<metric>`` per epoch, ``test/<metric>`` once.
"""

from __future__ import annotations

import json
import logging
import math
import re
import time
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ..agent import AgentConfig, ReplayBuffer, build_agent
from ..data.video import atomic_write_text
from ..env import BatchDashCamEnv, EnvConfig, make_observer
from ..evaluation.protocols import evaluate
from ..seeding import restore_rng_states, rng_states, seed_everything
from .checkpoints import CheckpointError, code_version, keep_last, load_checkpoint, machine_info, save_checkpoint
from .episodes import play_dataset, save_scores
from .preflight import PreflightError, check_train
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

log = logging.getLogger("drive.training")

RUN_CONFIG = "config.json"  # the resolved config, written when a run starts (resume reads it before epoch 1)


@dataclass
class LoopConfig:
    """The RL training schedule."""

    epochs: int = 3
    """An epoch plays about every training clip once (in batches of ``env_batch``)."""
    env_batch: int = 4
    """Clips stepped together by the batched environment."""
    start_steps: int = 256
    """Transitions collected with uniformly random actions before the first update (at most half of the first
    epoch's, so that learning starts in it)."""
    eval_batch: int = 8
    max_train_clips: int | None = None
    max_val_clips: int | None = None
    max_test_clips: int | None = None
    protocol: str = "corrected"
    """Evaluation protocol for validation and test (see drive.evaluation.protocols)."""
    select_metric: str = "auc_video"
    """Validation metric that picks the best checkpoint (higher is better)."""
    keep_checkpoints: int = 3
    checkpoint_every_updates: int = 0
    """Also write ``agent_update_NNNNNNNN.pt`` (agent, optimizers, RNG states, counters, config) every N updates;
    0: only at epoch ends. Runs resume from the epoch checkpoints."""
    checkpoint_buffer: bool = True
    """Keep the replay buffer in the epoch checkpoints, so that a resumed run continues exactly."""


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


def _limit(dataset, count: int | None):
    """At most ``count`` clips, evenly spaced over the split: lists are often sorted by label, and the first N
    clips could all be accidents."""
    if count is None or count >= len(dataset):
        return dataset
    return torch.utils.data.Subset(dataset, np.linspace(0, len(dataset) - 1, count).astype(int).tolist())


def saliency_model(cfg: TrainConfig, run_dir: Path, device):
    """The configured saliency checkpoint, or a network pretrained now on the training data's maps."""
    if cfg.saliency.checkpoint:
        return build_saliency(cfg.saliency).to(device)
    stage = SaliencyTrainConfig(data=cfg.data, saliency=cfg.saliency, seed=cfg.seed, device=str(device),
                                epochs=cfg.pretrain.epochs, loss=cfg.pretrain.loss,
                                max_train_clips=cfg.pretrain.max_clips, max_val_clips=cfg.pretrain.max_clips)
    stage.data = DataConfig(**{**asdict(cfg.data), "test_split": None})
    summary = train_saliency(stage, run_dir / "saliency", resume=bool(cfg.resume))
    log.info("saliency network pretrained: val CC %.3f", summary["best"]["val"]["cc"])
    return build_saliency(SaliencyModelConfig(checkpoint=summary["best_checkpoint"])).to(device)


EPOCH_CHECKPOINT = re.compile(r"agent_epoch_(\d+)\.pt")

#: Overrides that ``resume=RUN`` applies on top of the run's saved config: they change how long it runs, what it
#: keeps and where it logs, never what it computes. Any other override is refused (it would silently not apply).
RESUMABLE = ("train.epochs", "train.keep_checkpoints", "train.checkpoint_every_updates", "logger",
             "logger.tensorboard")


def epoch_checkpoints(run_dir: str | Path) -> list[Path]:
    """A run's epoch checkpoints, oldest first, ordered by epoch number (not as text: 1000 comes after 999)."""
    folder = Path(run_dir) / "checkpoints"
    numbered = [(int(m.group(1)), p) for p in folder.glob("agent_epoch_*.pt")
                if (m := EPOCH_CHECKPOINT.fullmatch(p.name))]
    return [p for _, p in sorted(numbered)]


def latest_checkpoint(run_dir: str | Path, map_location="cpu") -> tuple[Path, dict] | None:
    """The newest intact epoch checkpoint of a run and its payload (None when the run has none yet). A newer one
    that is truncated or unreadable is skipped with a warning that names it."""
    for path in reversed(epoch_checkpoints(run_dir)):
        try:
            return path, load_checkpoint(path, map_location, kind="agent")
        except CheckpointError as err:
            log.warning("skipping %s; falling back to the previous epoch checkpoint", err)
    return None


def _check_run_folder(run_dir: Path) -> None:
    if run_dir.is_file():
        kind = "a file"
        try:
            kind = f"a {load_checkpoint(run_dir).get('kind')} checkpoint file"
        except CheckpointError:
            pass
        raise PreflightError([f"resume={run_dir} is {kind}; resume takes the run folder of a drive-train run "
                              "(the folder holding checkpoints/ and config.json)"])
    if not run_dir.is_dir():
        raise PreflightError([f"resume={run_dir}: no such run folder"])
    if not (run_dir / RUN_CONFIG).is_file() and not epoch_checkpoints(run_dir):
        if list((run_dir / "checkpoints").glob("saliency_epoch_*.pt")):
            raise PreflightError([f"resume={run_dir} is a drive-train-saliency run folder, not a drive-train run"])
        raise PreflightError([f"resume={run_dir}: not a drive-train run folder (no {RUN_CONFIG} and no "
                              "checkpoints/agent_epoch_*.pt)"])


def resume_config(run_dir: str | Path, overrides: dict | None = None) -> TrainConfig:
    """The resolved config a run was started with, set to resume it, with ``overrides`` (dotted key -> value,
    keys from :data:`RESUMABLE` only) applied. Raises :class:`PreflightError` for any other key."""
    from omegaconf import OmegaConf

    run_dir = Path(run_dir)
    _check_run_folder(run_dir)
    refused = sorted(k for k in (overrides or {}) if k not in RESUMABLE)
    if refused:
        raise PreflightError([f"resume continues {run_dir} with its saved config; these overrides would change "
                              f"what it computes and are refused: {', '.join(refused)} (allowed with resume: "
                              f"{', '.join(RESUMABLE)})"])
    found = latest_checkpoint(run_dir)
    saved = found[1]["config"] if found else json.loads((run_dir / RUN_CONFIG).read_text())
    node = OmegaConf.merge(OmegaConf.structured(TrainConfig), saved)
    for key, value in (overrides or {}).items():
        OmegaConf.update(node, key, value, merge=isinstance(value, dict))  # a group (logger=none) merges
    cfg = OmegaConf.to_object(node)
    cfg.resume = str(run_dir)
    return cfg


def score(agent, dataset, observer, cfg: TrainConfig) -> tuple[dict, dict]:
    """Deterministic play over ``dataset`` and its metrics under the configured protocol."""

    def policy(obs, hidden):
        return agent.act(obs, hidden, deterministic=True)[:2] if cfg.agent.variant != "reinforce" else \
            _reinforce_policy(agent, obs, hidden)

    played = play_dataset(policy, agent.initial_hidden, dataset, observer, cfg.env, cfg.train.eval_batch)
    metrics = evaluate(played["scores"], played["labels"], played["toas"], played["fps"], protocol=cfg.train.protocol,
                       fixations=played["fixations"], gt_fixations=played["gt_fixations"],
                       gt_fixation_mask=played["gt_fixation_mask"])
    metrics["mean_reward"] = float(np.mean(np.concatenate(played["rewards"])))
    return metrics, played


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


def train(cfg: TrainConfig, run_dir: str | Path, writer=None) -> dict:
    """Train, validate every epoch, keep the checkpoint best on validation, test it once; return the summary.

    Before any compute the preflight checks the config and the data (every problem at once). With
    ``cfg.resume`` the run continues from its newest intact epoch checkpoint, or, if it was killed before its
    first epoch ended, from its saliency pretraining's last checkpoint.
    """
    run_dir, started = Path(run_dir), time.perf_counter()
    seed_everything(cfg.seed, cfg.deterministic)
    check_train(cfg, prepare=ensure_data)  # seconds; generates the synthetic data first if it is missing
    device = resolve_device(cfg.device)
    if not cfg.resume:
        atomic_write_text(run_dir / RUN_CONFIG, json.dumps(asdict(cfg), indent=2))
    splits = {
        "train": _limit(open_split(cfg.data, cfg.data.train_split, train=True), cfg.train.max_train_clips),
        "val": _limit(open_split(cfg.data, cfg.data.val_split), cfg.train.max_val_clips),
        "test": _limit(open_split(cfg.data, cfg.data.test_split), cfg.train.max_test_clips),
    }
    found = latest_checkpoint(run_dir) if cfg.resume else None
    resumed = found[1] if found else None
    last_good = found[0] if found else None  # what a stop on a non-finite number points the user to
    if resumed is not None:  # the saliency network of the interrupted run, not a new pretraining
        cfg.saliency.checkpoint = resumed["saliency_checkpoint"]
    observer = make_observer(saliency_model(cfg, run_dir, device), cfg.env, device)
    env = BatchDashCamEnv(splits["train"], observer, cfg.env, batch_size=cfg.train.env_batch,
                          autoreset=cfg.agent.variant != "reinforce")  # REINFORCE plays whole episodes
    agent = build_agent(cfg.agent, env.state_dim, -np.ones(3), np.ones(3), device=device)
    if writer is not None:
        writer.add_text("config", f"```\n{json.dumps(asdict(cfg), indent=2)}\n```")
        writer.add_scalar("model/agent_parameters", sum(p.numel() for p in agent.parameters()))
    steps_per_epoch = math.ceil(sum(clip_lengths(splits["train"])) / cfg.train.env_batch)
    ckpt_dir, history, best = run_dir / "checkpoints", [], None
    buffer = None
    if cfg.agent.variant != "reinforce":
        buffer = ReplayBuffer(cfg.agent.replay_size, env.state_dim, 3, cfg.agent.hidden_size if agent.recurrent else 0,
                              device=cfg.agent.buffer_device, memory_limit_mb=cfg.agent.buffer_memory_mb,
                              generator=torch.Generator(device=cfg.agent.buffer_device).manual_seed(cfg.seed))
    rollout = start(env, agent, seed=cfg.seed) if buffer is not None else None
    transitions, first_epoch = 0, 1
    # Learning starts within the first epoch even on a tiny dataset: at most half its transitions are random.
    warmup = min(cfg.train.start_steps, steps_per_epoch * cfg.train.env_batch // 2)
    if resumed is not None:
        first_epoch, history, best = resumed["epoch"] + 1, resumed["history"], resumed["best"]
        agent.restore(resumed["agent"])
        if buffer is not None:
            state = resumed["loop"]
            env.restore(state["env"])
            hidden = state["hidden"]
            rollout = type(rollout)(state["obs"].numpy(), None if hidden is None else
                                    tuple(h.to(agent.device) for h in hidden), {})
            transitions = state["transitions"]
            if state["buffer"] is not None:
                buffer.load_state_dict(state["buffer"])
            else:  # train.checkpoint_buffer=false: refill through a new warm-up
                warmup = transitions + warmup
                log.warning("the checkpoint holds no replay buffer (train.checkpoint_buffer=false): it refills "
                            "through a new warm-up of random actions, so this run will not end with the numbers "
                            "of an uninterrupted one")
        restore_rng_states(resumed["rng"])  # last: building everything above drew from the generators
        log.info("resuming %s after epoch %d (%s)", run_dir, resumed["epoch"], last_good.name)

    def base_payload(epoch: int) -> dict:
        """What every agent checkpoint holds: enough to rebuild, evaluate or predict with the agent."""
        return {"kind": "agent", "epoch": epoch, "agent": agent.checkpoint(), "rng": rng_states(),
                "config": json.loads(json.dumps(asdict(cfg))), "code_version": code_version(),
                "saliency_checkpoint": cfg.saliency.checkpoint or str(run_dir / "saliency" / "checkpoints" / "best.pt"),
                "frame_size": list(splits["train"][0].size), "step_fps": float(splits["train"][0].fps),
                "state_dim": env.state_dim}

    def snapshot(epoch: int, updates: int) -> None:
        save_checkpoint(ckpt_dir / f"agent_update_{updates:08d}.pt", {**base_payload(epoch), "updates": updates})
        keep_last(ckpt_dir, r"agent_update_(\d+)\.pt", cfg.train.keep_checkpoints)

    for epoch in tqdm(range(first_epoch, cfg.train.epochs + 1), desc="epochs", unit="epoch"):
        try:
            if buffer is not None:
                rollout, transitions, rewards = sac_steps(cfg, env, agent, buffer, rollout, transitions,
                                                           steps_per_epoch, warmup, writer, partial(snapshot, epoch))
            else:
                rewards = _reinforce_epoch(cfg, env, agent, splits["train"], writer)
        except NonFiniteError as err:
            where = last_good or "none yet (no epoch had finished)"
            raise NonFiniteError(f"epoch {epoch}, {err}; stopping. The last good checkpoint is {where}") from None
        val, _ = score(agent, splits["val"], observer, cfg)
        record = {"epoch": epoch, "train_reward": rewards, "val": val, "updates": agent.updates}
        history.append(record)
        _log(writer, "val", val, epoch)
        payload = {**base_payload(epoch), "metrics": record}
        chosen = val.get(cfg.train.select_metric)
        if chosen is not None and (best is None or chosen > best["val"][cfg.train.select_metric]):
            best = record
            save_checkpoint(ckpt_dir / "best.pt", payload)
        payload["history"], payload["best"] = history, best
        if buffer is not None:
            payload["loop"] = {"env": env.snapshot(), "obs": torch.from_numpy(rollout.obs), "transitions": transitions,
                               "hidden": None if rollout.hidden is None else tuple(h.cpu() for h in rollout.hidden),
                               "buffer": buffer.state_dict() if cfg.train.checkpoint_buffer else None}
        last_good = save_checkpoint(ckpt_dir / f"agent_epoch_{epoch:03d}.pt", payload)  # resumable state, last
        keep_last(ckpt_dir, r"agent_epoch_(\d+)\.pt", cfg.train.keep_checkpoints)
        log.info("epoch %d: train reward %.3f, val %s %.3f", epoch, rewards, cfg.train.select_metric,
                 float("nan") if chosen is None else chosen)
    if best is None:  # the selection metric was never defined: the last epoch's agent (loaded or trained) is best
        best = history[-1]
        save_checkpoint(ckpt_dir / "best.pt", {**base_payload(best["epoch"]), "metrics": best})
    agent.restore(load_checkpoint(ckpt_dir / "best.pt", map_location=device, kind="agent")["agent"])
    test, played = score(agent, splits["test"], observer, cfg)
    _log(writer, "test", test, best["epoch"])
    summary = {"best_epoch": best["epoch"], "select_metric": cfg.train.select_metric, "val": best["val"],
               "test": test, "history": history, "protocol": cfg.train.protocol, "code_version": code_version(),
               "machine": machine_info(device), "wall_seconds": time.perf_counter() - started}
    atomic_write_text(run_dir / "results.json", json.dumps(summary, indent=2))
    atomic_write_text(run_dir / "results.md", results_table(summary))
    save_scores(run_dir / "test_scores.npz", played)
    return summary


def sac_steps(cfg, env, agent, buffer, rollout, transitions, steps, warmup, writer=None, snapshot=None,
              progress: bool = True):
    """``steps`` batched env steps of SAC training: collect, then ``updates_per_step`` updates per step once the
    warm-up (``warmup`` random transitions) is over and the buffer holds a batch. Returns the rollout state, the
    transition count and the mean step reward. The training loop runs its epochs through this, and so does the
    end-to-end throughput benchmark."""
    rewards = []
    for _ in tqdm(range(steps), desc="steps", unit="step", leave=False, disable=not progress):
        explore = transitions < warmup
        rollout, info = collect_step(env, agent, buffer, rollout, random_actions=explore)
        transitions += env.batch_size
        rewards.append(float(np.mean(info["reward"])))  # the weighted reward the agent learns from
        if not explore and len(buffer) >= cfg.agent.batch_size:
            for _ in range(cfg.agent.updates_per_step):
                logs = agent.update(buffer.sample(cfg.agent.batch_size))
                check_finite(logs, agent.updates)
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


def check_finite(logs: dict[str, float], update: int) -> None:
    """Raise :class:`NonFiniteError` on a NaN or infinite loss (the training loop adds the last good checkpoint)."""
    bad = {k: v for k, v in logs.items() if not math.isfinite(v)}
    if bad:
        raise NonFiniteError(f"update {update}: non-finite {bad}")


def _log(writer, section: str, metrics: dict, step: int) -> None:
    if writer is None:
        return
    for key, value in metrics.items():
        if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
            writer.add_scalar(f"{section}/{key}", value, step)


def results_table(summary: dict) -> str:
    """A markdown table of the validation (best epoch) and test metrics."""
    keys = [k for k, v in summary["test"].items() if isinstance(v, (int, float)) and not isinstance(v, bool)]
    lines = [f"Protocol `{summary['protocol']}`; best epoch {summary['best_epoch']} by validation "
             f"`{summary['select_metric']}`.", "", "| metric | validation | test |", "|---|---|---|"]
    for key in keys:
        val = summary["val"].get(key)
        lines.append(f"| {key} | {'' if val is None else f'{val:.4g}'} | {summary['test'][key]:.4g} |")
    return "\n".join(lines) + "\n"
