"""``drive-train``: saliency model -> RL training over the training clips -> validation every epoch -> the best
checkpoint chosen on validation (never test) -> one test evaluation -> a results summary (JSON and markdown).

TensorBoard keys: ``loss/*`` and ``train/alpha`` from the agent's updates, ``train/reward`` (mean per step of
collected transitions), ``val/<metric>`` per epoch, ``test/<metric>`` once.
"""

from __future__ import annotations

import json
import logging
import math
import random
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
from ..seeding import seed_everything
from .checkpoints import code_version, keep_last, load_checkpoint, machine_info, save_checkpoint
from .episodes import play_dataset
from .rollout import collect_step, start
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
    summary = train_saliency(stage, run_dir / "saliency")
    log.info("saliency network pretrained: val CC %.3f", summary["best"]["val"]["cc"])
    return build_saliency(SaliencyModelConfig(checkpoint=summary["best_checkpoint"])).to(device)


def rng_states() -> dict:
    """Python, NumPy and torch generator states as tensors and plain values (``weights_only``-loadable)."""
    name, keys, pos, has_gauss, cached = np.random.get_state()  # noqa: NPY002  (the global stream, for resume)
    return {"python": random.getstate(), "torch": torch.get_rng_state(),
            "numpy": {"name": name, "keys": torch.from_numpy(keys.astype(np.int64)), "pos": int(pos),
                      "has_gauss": int(has_gauss), "cached": float(cached)}}


def restore_rng_states(states: dict) -> None:
    random.setstate(states["python"])
    torch.set_rng_state(states["torch"])
    n = states["numpy"]
    np.random.set_state((n["name"], n["keys"].numpy().astype(np.uint32), n["pos"], n["has_gauss"],  # noqa: NPY002
                         n["cached"]))


def latest_checkpoint(run_dir: str | Path) -> Path:
    """The newest epoch checkpoint of a run (what ``resume`` continues from)."""
    numbered = sorted((Path(run_dir) / "checkpoints").glob("agent_epoch_*.pt"))
    if not numbered:
        raise FileNotFoundError(f"{run_dir}: no checkpoints/agent_epoch_*.pt to resume from")
    return numbered[-1]


def resume_config(run_dir: str | Path) -> TrainConfig:
    """The resolved config a run was started with, set to resume it."""
    from omegaconf import OmegaConf

    saved = load_checkpoint(latest_checkpoint(run_dir))["config"]
    cfg = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(TrainConfig), saved))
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


def train(cfg: TrainConfig, run_dir: str | Path, writer=None) -> dict:
    run_dir, started = Path(run_dir), time.perf_counter()
    seed_everything(cfg.seed, cfg.deterministic)
    device = resolve_device(cfg.device)
    ensure_data(cfg.data)
    splits = {
        "train": _limit(open_split(cfg.data, cfg.data.train_split, train=True), cfg.train.max_train_clips),
        "val": _limit(open_split(cfg.data, cfg.data.val_split), cfg.train.max_val_clips),
        "test": _limit(open_split(cfg.data, cfg.data.test_split), cfg.train.max_test_clips),
    }
    resumed = load_checkpoint(latest_checkpoint(run_dir), map_location="cpu") if cfg.resume else None
    if resumed is not None:  # the saliency network of the interrupted run, not a new pretraining
        cfg.saliency.checkpoint = resumed["saliency_checkpoint"]
    observer = make_observer(saliency_model(cfg, run_dir, device), cfg.env, device)
    env = BatchDashCamEnv(splits["train"], observer, cfg.env, batch_size=cfg.train.env_batch,
                          autoreset=cfg.agent.variant != "reinforce")  # REINFORCE plays whole episodes
    agent = build_agent(cfg.agent, env.state_dim, -np.ones(3), np.ones(3), device=device)
    if writer is not None:
        writer.add_text("config", f"```\n{json.dumps(asdict(cfg), indent=2)}\n```")
        writer.add_scalar("model/agent_parameters", sum(p.numel() for p in agent.parameters()))
    clip_length = splits["train"][0].num_frames
    steps_per_epoch = math.ceil(len(splits["train"]) / cfg.train.env_batch) * clip_length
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
            buffer.load_state_dict(state["buffer"])
            env.restore(state["env"])
            hidden = state["hidden"]
            rollout = type(rollout)(state["obs"].numpy(), None if hidden is None else
                                    tuple(h.to(agent.device) for h in hidden), {})
            transitions = state["transitions"]
        restore_rng_states(resumed["rng"])  # last: building everything above drew from the generators
        log.info("resuming %s after epoch %d", run_dir, resumed["epoch"])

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
        if buffer is not None:
            rollout, transitions, rewards = sac_steps(cfg, env, agent, buffer, rollout, transitions,
                                                       steps_per_epoch, warmup, writer, partial(snapshot, epoch))
        else:
            rewards = _reinforce_epoch(cfg, env, agent, splits["train"], writer)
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
        save_checkpoint(ckpt_dir / f"agent_epoch_{epoch:03d}.pt", payload)  # the resumable state, written last
        keep_last(ckpt_dir, r"agent_epoch_(\d+)\.pt", cfg.train.keep_checkpoints)
        log.info("epoch %d: train reward %.3f, val %s %.3f", epoch, rewards, cfg.train.select_metric,
                 float("nan") if chosen is None else chosen)
    if best is None:  # the selection metric was never defined: fall back to the last epoch
        best = history[-1]
        save_checkpoint(ckpt_dir / "best.pt", payload)
    agent.restore(load_checkpoint(ckpt_dir / "best.pt", map_location=device)["agent"])
    test, played = score(agent, splits["test"], observer, cfg)
    _log(writer, "test", test, best["epoch"])
    summary = {"best_epoch": best["epoch"], "select_metric": cfg.train.select_metric, "val": best["val"],
               "test": test, "history": history, "protocol": cfg.train.protocol, "code_version": code_version(),
               "machine": machine_info(device), "wall_seconds": time.perf_counter() - started}
    atomic_write_text(run_dir / "results.json", json.dumps(summary, indent=2))
    atomic_write_text(run_dir / "results.md", results_table(summary))
    save_scores(run_dir / "test_scores.npz", played)
    return summary


def save_scores(path: Path, played: dict) -> None:
    """A score dump: ``scores`` (N, T_max) padded with NaN, ``lengths`` (N,), ``labels``, ``toas`` (steps),
    ``fps``, ``video_ids``, fixations (N, T_max, 2) with their ground truth and mask, and ``risk`` (N, T_max)
    seconds to collision when every clip has it (synthetic data). No pickled objects."""
    lengths = np.array([len(s) for s in played["scores"]])
    width = int(lengths.max())

    def pad(arrays, fill, tail=()):
        out = np.full((len(arrays), width, *tail), fill, dtype=np.float32 if fill is not False else bool)
        for i, a in enumerate(arrays):
            out[i, : len(a)] = a
        return out

    tmp = path.with_name(f".{path.stem}.partial.npz")
    np.savez(tmp, scores=pad(played["scores"], np.nan), lengths=lengths, labels=played["labels"],
             toas=played["toas"], fps=played["fps"], video_ids=np.array(played["video_ids"], dtype=str),
             fixations=pad(played["fixations"], np.nan, (2,)), gt_fixations=pad(played["gt_fixations"], np.nan, (2,)),
             gt_fixation_mask=pad(played["gt_fixation_mask"], False),
             **({"risk": pad(played["risk"], np.inf)} if all(r is not None for r in played["risk"]) else {}))
    tmp.replace(path)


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
        rewards.append(float(np.mean(info["reward_anticipation"]) + np.mean(info["reward_fixation"])))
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
    """One pass of complete episodes, ``env_batch`` clips at a time, one policy-gradient update each."""
    order = torch.randperm(len(dataset)).numpy()  # seeded by seed_everything
    returns = []
    for first in range(0, len(order) - cfg.train.env_batch + 1, cfg.train.env_batch):
        obs, info = env.reset(indices=order[first:first + cfg.train.env_batch])
        hidden = agent.initial_hidden(env.batch_size)
        keys = ("obs", "u", "reward", "label", "time", "toa", "gt_fixation", "gt_fixation_mask")
        episode = {k: [] for k in keys}
        for _ in range(env.episodes[0].length):
            action, u, hidden = agent.act(obs, hidden)
            next_obs, reward, _, _, step_info = env.step(action)
            for key, value in (("obs", obs), ("u", u), ("reward", reward), ("label", step_info["label"]),
                               ("time", step_info["time"]), ("toa", step_info["toa_time"]),
                               ("gt_fixation", step_info["gt_fixation_action"]),
                               ("gt_fixation_mask", step_info["gt_fixation_mask"])):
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
    """Stop the run on a NaN or infinite loss; the checkpoints already written are the last good ones."""
    bad = {k: v for k, v in logs.items() if not math.isfinite(v)}
    if bad:
        raise FloatingPointError(f"update {update}: non-finite {bad}; stopping. The last good checkpoint is the "
                                 "newest agent_epoch_*.pt in the run's checkpoints/ folder")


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
