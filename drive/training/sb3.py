"""``drive-train algo=ppo|td3|sac_sb3|dqn``: Stable-Baselines3's learners in the DashCam environment, on the run
skeleton every learner shares (``pip install -e ".[baselines]"``).

SB3 trains on the training clips through :class:`~drive.env.vec.BatchVecEnv`: the ``train.env_batch`` clips of
the batched environment DRIVE's agent plays, as SB3's vectorised environments, so one saliency forward serves
the whole batch. PPO, TD3 and SAC act on the continuous ``[score, x, y]``; DQN on an
:class:`~drive.env.wrappers.ActionGrid` (score levels x fixations). SB3's policies are feed-forward (DRIVE's
accident head has an LSTM cell, which none of these has): ``algo.sb3.frame_stack`` k > 1 shows them the last k
states instead. Off-policy learners take one gradient step per batched env step (SB3's ``train_freq=1``,
``gradient_steps=1``, counted in steps of the vectorised env); PPO's rollout is ``algo.sb3.n_steps`` transitions
in all, ``n_steps / env_batch`` per clip slot (rounded up). Validation and test play the policy
deterministically through DRIVE's own episodes and metrics
(:func:`drive.training.env_learner.score_policy`), so the rows compare with DRIVE's agent's.

Checkpoints hold SB3's own saved model (its zip, as bytes). A resumed run continues from the epoch's weights,
but SB3's replay or rollout buffer and its position in the episodes are not kept, so it does not end with the
numbers of an uninterrupted run (it says so when it resumes).
"""

from __future__ import annotations

import io
import logging
import math

import numpy as np
import torch

from ..env.wrappers import ActionGrid, stack_states
from .algo import SB3_CLASSES
from .env_learner import EnvWorkspace, score_policy

log = logging.getLogger("drive.training")


def sb3_problems(algo: str) -> list[str]:
    """What keeps ``algo`` from running: Stable-Baselines3 not installed."""
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        return [f"algo.name={algo} needs Stable-Baselines3: pip install -e \".[baselines]\""]
    return []


class SB3Workspace(EnvWorkspace):
    """One of SB3's PPO, TD3, SAC or DQN (``cfg.algo.name``) on the DashCam environment."""

    @classmethod
    def learner_problems(cls, cfg, found: list[str]) -> list[str]:
        """Stable-Baselines3 installed (the ``baselines`` extra) and, for DQN, a sound action grid."""
        problems = sb3_problems(cfg.algo.name)
        sb3 = cfg.algo.sb3
        if cfg.algo.name == "dqn" and (len(sb3.grid) != 2 or min(sb3.grid) < 1 or sb3.score_bins < 2):
            problems.append("algo.sb3: the DQN action grid needs score_bins >= 2 and grid=[columns, rows] >= 1")
        return problems

    def setup(self, resumed: dict | None) -> None:
        import stable_baselines3

        from ..env.vec import BatchVecEnv

        cfg, opts = self.cfg, self.cfg.algo.sb3
        self.setup_env(resumed, autoreset=True)
        self.discrete = cfg.algo.name == "dqn"
        self.grid = ActionGrid(opts.score_bins, tuple(opts.grid)) if self.discrete else None
        self.vec_env = BatchVecEnv(self.env, opts.frame_stack, self.grid)
        self.model_class = getattr(stable_baselines3, SB3_CLASSES[cfg.algo.name])
        if resumed is not None:
            self.load_model(resumed)
            log.warning("an SB3 learner resumes from the epoch's weights: its replay or rollout buffer and its "
                        "place in the episodes were not kept, so this run will not end with the numbers of an "
                        "uninterrupted one")
            return
        kwargs = {"learning_rate": opts.learning_rate, "gamma": opts.gamma,
                  "policy_kwargs": {"net_arch": list(opts.net_arch)}}
        if cfg.algo.name == "ppo":
            kwargs.update(n_steps=max(1, math.ceil(opts.n_steps / self.vec_env.num_envs)),
                          batch_size=opts.batch_size)
        else:
            kwargs.update(batch_size=opts.batch_size, learning_starts=opts.learning_starts,
                          buffer_size=opts.buffer_size)
        self.model = self.model_class("MlpPolicy", self.vec_env, seed=cfg.seed, device=str(self.device), verbose=0,
                                      **kwargs)

    def train_epoch(self, epoch: int) -> dict:
        self.vec_env.rewards.clear()
        transitions = self.steps_per_epoch * self.cfg.train.env_batch  # about one pass over the training clips
        self.model.learn(total_timesteps=transitions, reset_num_timesteps=False, progress_bar=False)
        rewards = self.vec_env.rewards
        if self.writer is not None and rewards:
            self.writer.add_scalar("train/reward", float(np.mean(rewards)), self.model.num_timesteps)
        return {"train_reward": float(np.mean(rewards)) if rewards else float("nan"),
                "env_steps": int(self.model.num_timesteps)}

    def score(self, split: str) -> tuple[dict, dict]:
        k = self.cfg.algo.sb3.frame_stack

        def policy(obs, history):
            seen = obs
            if k > 1:  # the same stack FrameStack builds: zeros before the clip's first state
                history = stack_states(history, obs, k)
                seen = history.reshape(len(obs), -1)
            actions, _ = self.model.predict(seen, deterministic=True)
            return (self.grid.actions(actions) if self.discrete else np.asarray(actions, np.float32)), history

        return score_policy(policy, lambda batch: None, self.splits[split], self.observer, self.cfg)

    def model_state(self, epoch: int) -> dict:
        buffer = io.BytesIO()
        self.model.save(buffer)
        return {"sb3_model": torch.frombuffer(bytearray(buffer.getvalue()), dtype=torch.uint8),
                **self.env_state()}

    def load_model(self, payload: dict) -> None:
        data = io.BytesIO(payload["sb3_model"].numpy().tobytes())
        self.model = self.model_class.load(data, env=self.vec_env, device=str(self.device))
