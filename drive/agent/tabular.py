"""Tabular Q-learning and SARSA over discrete states and actions (Sutton & Barto, §6.4-6.5).

The DashCam state becomes one of K cells (:class:`drive.env.wrappers.StateCodebook`) and the action one of a
grid of [score, fixation] choices (:class:`drive.env.wrappers.ActionGrid`). One table Q (K, A) is learnt:

* Q-learning (off-policy): Q(s, a) += lr (r + gamma (1 - d) max_b Q(s', b) - Q(s, a));
* SARSA (on-policy): Q(s, a) += lr (r + gamma (1 - d) Q(s', a') - Q(s, a)), a' the action actually taken next;

with d = 1 where the transition ends the task (the clip's end, as ``AgentConfig.clip_end: terminal``). Actions
are epsilon-greedy with epsilon decaying linearly from ``epsilon_start`` to ``epsilon_end`` over
``epsilon_decay_steps`` transitions; ties in the greedy choice go to the lowest index.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

RULES = ("q_learning", "sarsa")


@dataclass
class TabularConfig:
    """Tabular learner settings (``algo.tabular`` of ``drive-train algo=q_learning|sarsa``)."""

    cells: int = 64
    """K, the number of state cells (k-means centres fitted on training states)."""
    fit_clips: int = 64
    """Training clips whose states (played with random actions) the codebook is fitted on."""
    score_bins: int = 5
    """Accident score levels of the action grid (0, 0.25, ..., 1 for 5)."""
    grid: list[int] = field(default_factory=lambda: [3, 3])
    """Fixation choices, (columns, rows), evenly spaced over the picture, its corners included."""
    lr: float = 0.1
    gamma: float = 0.99
    epsilon_start: float = 1.0
    epsilon_end: float = 0.05
    epsilon_decay_steps: int = 20_000
    """Transitions over which epsilon falls linearly from ``epsilon_start`` to ``epsilon_end``."""

    def __post_init__(self) -> None:
        if self.cells < 1 or self.fit_clips < 1 or self.epsilon_decay_steps < 1:
            raise ValueError(f"cells, fit_clips and epsilon_decay_steps must be >= 1, got {self.cells}, "
                             f"{self.fit_clips} and {self.epsilon_decay_steps}")
        if not 0 < self.lr <= 1 or not 0 <= self.gamma <= 1:
            raise ValueError(f"need 0 < lr <= 1 and 0 <= gamma <= 1, got lr={self.lr}, gamma={self.gamma}")
        if not 0 <= self.epsilon_end <= self.epsilon_start <= 1:
            raise ValueError("need 0 <= epsilon_end <= epsilon_start <= 1, got "
                             f"{self.epsilon_end} and {self.epsilon_start}")


class TabularAgent:
    """A Q table (``states`` x ``actions``) with the ``rule``'s update ("q_learning" or "sarsa") and
    epsilon-greedy actions."""

    def __init__(self, states: int, actions: int, config: TabularConfig | None = None, rule: str = "q_learning"):
        if rule not in RULES:
            raise ValueError(f"tabular rule must be one of {RULES}, got {rule!r}")
        self.config, self.rule = config or TabularConfig(), rule
        self.q = np.zeros((states, actions), np.float64)
        self.transitions = 0  # counts epsilon's schedule
        self.updates = 0

    def epsilon(self) -> float:
        cfg = self.config
        progress = min(1.0, self.transitions / max(1, cfg.epsilon_decay_steps))
        return cfg.epsilon_start + (cfg.epsilon_end - cfg.epsilon_start) * progress

    def greedy(self, cells: np.ndarray) -> np.ndarray:
        return self.q[np.asarray(cells, dtype=np.int64)].argmax(axis=1)

    def act(self, cells: np.ndarray, rng: np.random.Generator, explore: bool = True) -> np.ndarray:
        """(B,) cell indices -> (B,) action indices: epsilon-greedy (``explore``) or greedy."""
        actions = self.greedy(cells)
        if explore:
            random = rng.random(len(actions)) < self.epsilon()
            actions = np.where(random, rng.integers(0, self.q.shape[1], len(actions)), actions)
        return actions

    def update(self, cells, actions, rewards, next_cells, next_actions, done) -> float:
        """One update per transition, in order (so repeated (s, a) pairs in a batch compound exactly as one at a
        time); ``next_actions`` are SARSA's a' (ignored by Q-learning). Returns the mean absolute TD error."""
        cfg, errors = self.config, []
        for s, a, r, s2, a2, d in zip(cells, actions, rewards, next_cells, next_actions, done, strict=True):
            if d:
                bootstrap = 0.0
            elif self.rule == "q_learning":
                bootstrap = self.q[s2].max()
            else:
                bootstrap = self.q[s2, a2]
            error = float(r) + cfg.gamma * bootstrap - self.q[s, a]
            self.q[s, a] += cfg.lr * error
            errors.append(abs(error))
        self.transitions += len(errors)
        self.updates += len(errors)
        return float(np.mean(errors)) if errors else 0.0

    def checkpoint(self) -> dict:
        return {"q": torch.from_numpy(self.q.copy()), "transitions": self.transitions, "updates": self.updates}

    def restore(self, payload: dict) -> None:
        q = payload["q"].numpy()
        if q.shape != self.q.shape:
            raise ValueError(f"the checkpoint's Q table is {q.shape}, this agent's {self.q.shape}")
        self.q = q.astype(np.float64).copy()
        self.transitions, self.updates = int(payload["transitions"]), int(payload["updates"])
