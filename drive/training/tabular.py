"""``drive-train algo=q_learning`` and ``algo=sarsa``: tabular learners in the DashCam environment, on the run
skeleton every learner shares.

The state is one of ``algo.tabular.cells`` cells of a k-means codebook fitted, before the first epoch, on the
states of ``fit_clips`` training clips played with uniformly random actions; the action is one of an
:class:`~drive.env.wrappers.ActionGrid` of accident scores and fixations. The episodes, rewards, validation,
selection and test are DRIVE's own (:class:`drive.training.env_learner.EnvWorkspace`,
:func:`drive.training.env_learner.score_policy`), so the metrics compare with its agent's. What the table lacks
for this task: no memory of the clip (the cell is the current state only) and a coarse view of it (K cells for a
128-number state), and a score of five levels.

TensorBoard keys: ``train/reward``, ``train/epsilon``, ``loss/td_error`` every 20 steps; ``val/*``, ``test/*``.
"""

from __future__ import annotations

import json

import numpy as np
import torch
from tqdm import tqdm

from ..agent.tabular import TabularAgent
from ..data import open_split
from ..env import BatchDashCamEnv
from ..env.wrappers import ActionGrid, StateCodebook
from ..runs.workspace import NonFiniteError, limit_clips
from .env_learner import EnvWorkspace, score_policy


class TabularWorkspace(EnvWorkspace):
    """Q-learning or SARSA (``cfg.algo.name``) on a state codebook and an action grid."""

    @classmethod
    def learner_problems(cls, cfg, found: list[str]) -> list[str]:
        """A sound action grid, and (once the shared checks found nothing) enough training states for the
        codebook: it fits ``algo.tabular.cells`` k-means cells on the states of ``fit_clips`` training clips, at
        most one state per step, so their steps (from the split's list, nothing decoded) must reach the cells, or
        the fit would fail after the saliency pretraining."""
        tab, data = cfg.algo.tabular, cfg.data
        if len(tab.grid) != 2 or min(tab.grid) < 1 or tab.score_bins < 2:
            return [f"algo.tabular: the action grid needs score_bins >= 2 and grid=[columns, rows] >= 1, "
                    f"got score_bins={tab.score_bins}, grid={list(tab.grid)}"]
        if found:
            return []
        records = open_split(data, data.train_split, train=True, maps=False).records
        chosen = limit_clips(limit_clips(list(range(len(records))), cfg.train.max_train_clips), tab.fit_clips)
        steps = sum(len(records[i].sampled_indices(data.frame_interval)) for i in chosen)
        if steps < tab.cells:
            return [f"algo.tabular.cells={tab.cells}: the codebook is fitted on the states of {len(chosen)} "
                    f"training clip(s) (algo.tabular.fit_clips={tab.fit_clips}), which give at most {steps} "
                    f"distinct states; set algo.tabular.cells to at most {steps}, or fit on more or longer clips"]
        return []

    def setup(self, resumed: dict | None) -> None:
        cfg = self.cfg
        tab = cfg.algo.tabular
        self.setup_env(resumed, autoreset=True)
        self.grid = ActionGrid(tab.score_bins, tuple(tab.grid))
        self.rng = np.random.default_rng(cfg.seed)
        if resumed is not None:
            self.codebook = StateCodebook.from_state_dict(resumed["codebook"])
        else:
            self.codebook = StateCodebook.fit(self._random_states(), tab.cells, seed=cfg.seed)
        self.agent = TabularAgent(self.codebook.k, self.grid.n, tab, cfg.algo.name)
        self.obs, _ = self.env.reset(seed=cfg.seed)
        self.actions = self.agent.act(self.codebook.assign(self.obs), self.rng)
        if resumed is not None:
            self.agent.restore(resumed["tabular"])
            loop = resumed["loop"]
            self.env.restore(loop["env"])
            self.obs, self.actions = loop["obs"].numpy(), loop["actions"].numpy()
            self.rng.bit_generator.state = json.loads(loop["rng"])

    def _random_states(self) -> np.ndarray:
        """The states of ``fit_clips`` training clips (evenly spaced), played with uniformly random actions."""
        cfg = self.cfg
        clips = limit_clips(self.splits["train"], cfg.algo.tabular.fit_clips)
        states = []
        for first in range(0, len(clips), cfg.train.env_batch):
            indices = list(range(first, min(first + cfg.train.env_batch, len(clips))))
            env = BatchDashCamEnv(clips, self.observer, cfg.env, batch_size=len(indices), shuffle=False,
                                  autoreset=False)
            obs, _ = env.reset(indices=indices)
            active = np.ones(len(indices), bool)
            while active.any():
                states.append(obs[active])
                obs, _, _, truncated, info = env.step(self.rng.uniform(-1, 1, (len(indices), 3)).astype(np.float32))
                active = info["active"] & ~truncated
        return np.concatenate(states)

    def train_epoch(self, epoch: int) -> dict:
        env, agent, book = self.env, self.agent, self.codebook
        rewards, errors = [], []
        for _ in tqdm(range(self.steps_per_epoch), desc="steps", unit="step", leave=False):
            cells = book.assign(self.obs)
            next_obs, reward, terminated, truncated, info = env.step(self.grid.actions(self.actions))
            if not np.isfinite(reward).all():
                raise NonFiniteError(f"non-finite reward {reward.tolist()} from clips {info['video_id']}")
            done = terminated | truncated  # the clip's end is the task's end (AgentConfig.clip_end: terminal)
            final = np.where(info["_final_obs"][:, None], info["final_obs"], next_obs)
            next_cells = book.assign(final)
            next_actions = agent.act(next_cells, self.rng)  # SARSA's a' (ignored where done)
            errors.append(agent.update(cells, self.actions, reward, next_cells, next_actions, done))
            if done.any():  # a new clip began in those slots: its first action comes from its first state
                fresh = agent.act(book.assign(next_obs[done]), self.rng)
                next_actions = next_actions.copy()
                next_actions[done] = fresh
            self.obs, self.actions = next_obs, next_actions
            rewards.append(float(np.mean(reward)))
            if self.writer is not None and len(rewards) % 20 == 0:
                self.writer.add_scalar("train/reward", rewards[-1], agent.updates)
                self.writer.add_scalar("train/epsilon", agent.epsilon(), agent.updates)
                self.writer.add_scalar("loss/td_error", errors[-1], agent.updates)
        return {"train_reward": float(np.mean(rewards)), "td_error": float(np.mean(errors)),
                "epsilon": agent.epsilon(), "updates": agent.updates, "env_steps": agent.transitions}

    def score(self, split: str) -> tuple[dict, dict]:
        def policy(obs, hidden):
            return self.grid.actions(self.agent.greedy(self.codebook.assign(obs))), hidden

        return score_policy(policy, lambda batch: None, self.splits[split], self.observer, self.cfg)

    def model_state(self, epoch: int) -> dict:
        return {"tabular": self.agent.checkpoint(), "codebook": self.codebook.state_dict(),
                "action_grid": [self.grid.score_bins, *self.grid.grid], **self.env_state()}

    def loop_state(self) -> dict:
        return {"env": self.env.snapshot(), "obs": torch.from_numpy(self.obs),
                "actions": torch.from_numpy(np.asarray(self.actions, np.int64)),
                "rng": json.dumps(self.rng.bit_generator.state)}

    def load_model(self, payload: dict) -> None:
        self.codebook = StateCodebook.from_state_dict(payload["codebook"])
        self.agent.restore(payload["tabular"])
