"""``drive-train``: saliency model -> RL training over the training clips -> validation every epoch -> the best
checkpoint chosen on validation (never test) -> one test evaluation -> a results summary (JSON and markdown).

:class:`RLWorkspace` supplies what RL training does to the run skeleton every learner shares
(:class:`drive.runs.workspace.Workspace`): how it builds the env and the agent, collects and updates for an
epoch, scores a split and what its checkpoints hold.

TensorBoard keys: ``loss/*`` and ``train/alpha`` from the agent's updates, ``train/reward`` (mean per step of
collected transitions), ``val/<metric>`` per epoch, ``test/<metric>`` once.

Under torchrun (``algo=sac_drive``, SAC variants) each of the W processes steps its own batched env over every
W-th training clip with ``train.env_batch / W`` slots and keeps its own replay buffer, from which it samples
``agent.batch_size / W`` transitions per update: ``env_batch`` and ``batch_size`` stay the run's totals. Before
every optimizer step (critic, policy, temperature, autoencoder) the gradients are averaged over the processes
(:func:`drive.runs.distributed.average_gradients`, an optimizer step pre-hook), so the agents stay identical;
``train.check_replicas`` verifies it after every update. Validation and test are played in shards and scored on
rank 0 over every clip in order; rank 0 alone logs and writes.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import asdict
from functools import partial

import numpy as np
import torch
from tqdm import tqdm

from ..agent import ReplayBuffer, build_agent
from ..data import open_split
from ..runs import distributed
from ..runs.checkpoints import keep_last, save_checkpoint
from ..runs.workspace import NonFiniteError
from .env_learner import EnvWorkspace, TrainConfig, check_finite, score_policy
from .rollout import collect_step, start

log = logging.getLogger("drive.training")




def score(agent, dataset, observer, cfg: TrainConfig) -> tuple[dict, dict]:
    """Deterministic play of a SAC or REINFORCE agent over ``dataset`` and its metrics under the configured
    protocol."""

    def policy(obs, hidden):
        return agent.act(obs, hidden, deterministic=True)[:2] if cfg.agent.variant != "reinforce" else \
            _reinforce_policy(agent, obs, hidden)

    return score_policy(policy, agent.initial_hidden, dataset, observer, cfg)


def _reinforce_policy(agent, obs, hidden):
    action, _, new_hidden = agent.act(obs, hidden, deterministic=True)
    return action, new_hidden


class RLWorkspace(EnvWorkspace):
    """``drive-train`` with ``algo=sac_drive`` (the default): DRIVE's agent (SAC and its variants with a replay
    buffer, or REINFORCE on whole episodes) in the batched env."""

    @classmethod
    def learner_problems(cls, cfg, found: list[str]) -> list[str]:
        """REINFORCE updates once per ``train.env_batch`` whole episodes: the split must hold that many clips."""
        if cfg.agent.variant != "reinforce" or found:
            return []
        clips = len(open_split(cfg.data, cfg.data.train_split, train=True))
        if cfg.train.max_train_clips is not None:
            clips = min(clips, cfg.train.max_train_clips)
        if clips < cfg.train.env_batch:
            return [f"agent.variant=reinforce updates once per {cfg.train.env_batch} whole episodes "
                    f"(train.env_batch), but the training split has {clips} clip(s): lower train.env_batch"]
        return []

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
        self.transitions = state["transitions"]
        if state["buffer"] is not None:
            self.buffer.load_state_dict(state["buffer"])
        else:  # train.checkpoint_buffer=false: refill through a new warm-up
            self.warmup = self.transitions + self.warmup
            log.warning("the checkpoint holds no replay buffer (train.checkpoint_buffer=false): it refills "
                        "through a new warm-up of random actions, so this run will not end with the numbers "
                        "of an uninterrupted one")
        episode = state.get("episode")  # absent from checkpoints written before sequence replay: new ids
        episode = episode.numpy() if episode is not None else \
            self.buffer.max_episode() + 1 + np.arange(self.env.batch_size, dtype=np.int64)
        self.rollout = type(self.rollout)(state["obs"].numpy(), None if hidden is None else
                                          tuple(h.to(self.agent.device) for h in hidden), {}, episode)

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
                "episode": torch.from_numpy(rollout.episode),
                "buffer": self.buffer.state_dict() if self.cfg.train.checkpoint_buffer else None}

    def load_model(self, payload: dict) -> None:
        self.agent.restore(payload["agent"])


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
                logs = agent.update(replay_batch(buffer, cfg.agent, batch_size))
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


def replay_batch(buffer, agent_cfg, batch_size: int) -> dict:
    """What one update reads: ``batch_size`` transitions, or with ``agent.sequence_length`` N > 0
    ``batch_size // N`` runs of ``burn_in + N`` consecutive steps."""
    length = agent_cfg.sequence_length
    if length <= 0:
        return buffer.sample(batch_size)
    return buffer.sample_sequences(max(1, batch_size // length), agent_cfg.burn_in + length)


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
