"""Views of the DashCam environment for learners built for other spaces: a discrete action grid (DQN, tabular
learners), a stack of past states (feed-forward policies, which have no recurrent head to remember with) and a
k-means codebook that turns the state into one of K cells (tabular learners).

Each view is a plain array mapping (:class:`ActionGrid`, :class:`StateCodebook`, :func:`stack_states`) that the
batched training loops use directly, wrapped as a gymnasium wrapper (:class:`DiscreteActions`,
:class:`FrameStack`, :class:`DiscreteStates`) for single-environment libraries such as Stable-Baselines3.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class ActionGrid:
    """Discrete actions: ``score_bins`` accident scores x a ``grid`` = (columns, rows) of fixations.

    Action ``i`` is the env action ``[score, x, y]`` in [-1, 1] with score level ``i // (columns * rows)`` and
    fixation ``i % (columns * rows)`` (x fastest). The levels are evenly spaced over [-1, 1] including both ends,
    so the grid holds the picture's corners and, for odd sizes, its centre exactly, and score levels 0 and 1;
    with 5 levels the scores are 0, 0.25, 0.5, 0.75 and 1. An alarm (score >= 0.5) is level ``score_bins // 2``
    and up.
    """

    def __init__(self, score_bins: int = 5, grid: tuple[int, int] = (3, 3)):
        columns, rows = (int(v) for v in grid)
        if score_bins < 2 or columns < 1 or rows < 1:
            raise ValueError(f"an action grid needs >= 2 score levels and >= 1 fixation per side, got "
                             f"score_bins={score_bins}, grid={tuple(grid)}")
        self.score_bins, self.grid = int(score_bins), (columns, rows)
        scores = np.linspace(-1.0, 1.0, self.score_bins)
        xs = np.linspace(-1.0, 1.0, columns) if columns > 1 else np.zeros(1)
        ys = np.linspace(-1.0, 1.0, rows) if rows > 1 else np.zeros(1)
        s, y, x = np.meshgrid(scores, ys, xs, indexing="ij")
        self.table = np.stack([s.ravel(), x.ravel(), y.ravel()], axis=1).astype(np.float32)  # (n, 3)

    @property
    def n(self) -> int:
        return len(self.table)

    def actions(self, indices) -> np.ndarray:
        """(N,) action indices -> (N, 3) env actions."""
        indices = np.asarray(indices, dtype=np.int64)
        if indices.size and (indices.min() < 0 or indices.max() >= self.n):
            raise ValueError(f"action indices must lie in [0, {self.n}), got {indices.min()}..{indices.max()}")
        return self.table[indices]

    def nearest(self, actions) -> np.ndarray:
        """(N, 3) env actions -> (N,) index of the closest grid action (Euclidean, in action units)."""
        actions = np.asarray(actions, dtype=np.float32).reshape(-1, 3)
        return ((actions[:, None, :] - self.table[None]) ** 2).sum(axis=2).argmin(axis=1)


class StateCodebook:
    """K cells of the state space: k-means centres fitted on states, each state assigned to its nearest centre.

    ``fit(states (N, D), k, seed)`` runs scikit-learn's k-means (k-means++ starts, ``n_init`` restarts, seeded);
    ``assign(states (N, D)) -> (N,)`` cell indices by squared Euclidean distance. The centres are the whole
    state (:meth:`state_dict`), so a checkpoint rebuilds the same cells.
    """

    def __init__(self, centres: np.ndarray):
        centres = np.asarray(centres, dtype=np.float32)
        if centres.ndim != 2 or len(centres) < 1:
            raise ValueError(f"a codebook needs centres of shape (K, D), got {centres.shape}")
        self.centres = centres

    @classmethod
    def fit(cls, states: np.ndarray, k: int, seed: int = 0, n_init: int = 3) -> StateCodebook:
        from sklearn.cluster import KMeans

        states = np.asarray(states, dtype=np.float32)
        if states.ndim != 2:
            raise ValueError(f"states must be (N, D), got {states.shape}")
        distinct = len(np.unique(states, axis=0))
        if distinct < k:
            raise ValueError(f"{k} cells need at least {k} distinct states, got {distinct} (of {len(states)})")
        km = KMeans(n_clusters=k, n_init=n_init, random_state=seed).fit(states)
        return cls(km.cluster_centers_)

    @property
    def k(self) -> int:
        return len(self.centres)

    @property
    def dim(self) -> int:
        return self.centres.shape[1]

    def assign(self, states) -> np.ndarray:
        states = np.asarray(states, dtype=np.float32).reshape(-1, self.dim)
        # ||s - c||^2 = ||s||^2 - 2 s.c + ||c||^2; the first term does not change the argmin
        scores = states @ self.centres.T * -2.0 + (self.centres**2).sum(axis=1)[None]
        return scores.argmin(axis=1)

    def state_dict(self) -> dict:
        import torch

        return {"centres": torch.from_numpy(self.centres.copy())}

    @classmethod
    def from_state_dict(cls, state: dict) -> StateCodebook:
        return cls(state["centres"].numpy())


def stack_states(history: np.ndarray | None, obs: np.ndarray, k: int, reset: np.ndarray | None = None) -> np.ndarray:
    """The last ``k`` states per slot, oldest first: ``history`` (B, k, D) or None, the new ``obs`` (B, D) ->
    (B, k, D). Slots whose ``reset`` is True (a new clip began) start over: zeros, then the new state."""
    obs = np.asarray(obs, dtype=np.float32)
    if history is None:
        history = np.zeros((len(obs), k, obs.shape[1]), np.float32)
    history = np.concatenate([history[:, 1:], obs[:, None]], axis=1)
    if reset is not None and np.any(reset):
        history[reset, :-1] = 0.0
    return history


class DiscreteActions(gym.ActionWrapper):
    """The DashCam environment with :class:`ActionGrid` actions: ``Discrete(score_bins x columns x rows)``."""

    def __init__(self, env: gym.Env, score_bins: int = 5, grid: tuple[int, int] = (3, 3)):
        super().__init__(env)
        self.grid = ActionGrid(score_bins, grid)
        self.action_space = spaces.Discrete(self.grid.n)

    def action(self, action) -> np.ndarray:
        return self.grid.actions([int(action)])[0]


class FrameStack(gym.Wrapper):
    """Observations of the last ``k`` states, concatenated oldest first into ``Box(k x D)``; before a clip has
    k states the missing ones are zeros. Gives a feed-forward policy a short memory of the clip."""

    def __init__(self, env: gym.Env, k: int = 4):
        super().__init__(env)
        if k < 1:
            raise ValueError(f"k must be >= 1, got {k}")
        self.k = k
        box = env.observation_space
        self.observation_space = spaces.Box(np.tile(box.low, k), np.tile(box.high, k), (k * box.shape[0],),
                                            box.dtype)
        self._history: np.ndarray | None = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._history = stack_states(None, obs[None], self.k)
        return self._history.reshape(-1), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._history = stack_states(self._history, obs[None], self.k)
        return self._history.reshape(-1), reward, terminated, truncated, info


class DiscreteStates(gym.ObservationWrapper):
    """The DashCam environment seen through a :class:`StateCodebook`: observations are cell indices."""

    def __init__(self, env: gym.Env, codebook: StateCodebook):
        super().__init__(env)
        if codebook.dim != env.observation_space.shape[0]:
            raise ValueError(f"the codebook's states have {codebook.dim} numbers, the env's "
                             f"{env.observation_space.shape[0]}")
        self.codebook = codebook
        self.observation_space = spaces.Discrete(codebook.k)

    def observation(self, observation) -> int:
        return int(self.codebook.assign(observation)[0])
