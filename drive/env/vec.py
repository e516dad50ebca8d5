"""The batched DashCam environment as a Stable-Baselines3 ``VecEnv`` (needs ``pip install -e ".[baselines]"``).

:class:`BatchVecEnv` hands SB3 the B clips of a :class:`~drive.env.BatchDashCamEnv` at once, so one saliency
forward and one foveation serve B transitions, as in DRIVE's own loop, instead of SB3's ``DummyVecEnv`` stepping
B single-clip environments one after another. It follows ``DummyVecEnv``'s conventions exactly: a slot whose
clip ends returns the next clip's first observation, with the ended clip's last one in
``info["terminal_observation"]`` and ``info["TimeLimit.truncated"]`` set (the clip's end is a truncation).

The views of :mod:`drive.env.wrappers` apply on the batch: ``frame_stack`` k > 1 observes the last k states
(:func:`~drive.env.wrappers.stack_states`, zeros before a clip's first state, as
:class:`~drive.env.wrappers.FrameStack`) and ``grid`` takes ``Discrete`` actions of an
:class:`~drive.env.wrappers.ActionGrid` (as :class:`~drive.env.wrappers.DiscreteActions`).

Not imported by :mod:`drive.env` itself: only SB3 users load this module.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv

from .batch import BatchDashCamEnv
from .wrappers import ActionGrid, stack_states


class BatchVecEnv(VecEnv):
    """``env``'s ``batch_size`` slots as SB3's ``num_envs``; it must reset its slots itself (``autoreset=True``).

    ``rewards`` keeps every reward paid since it was last cleared (a list of floats), for the epoch's log.
    """

    render_mode = None

    def __init__(self, env: BatchDashCamEnv, frame_stack: int = 1, grid: ActionGrid | None = None):
        if not env.autoreset:
            raise ValueError("BatchVecEnv needs a BatchDashCamEnv with autoreset=True (SB3 never resets one slot)")
        if frame_stack < 1:
            raise ValueError(f"frame_stack must be >= 1, got {frame_stack}")
        self.env, self.k, self.grid = env, int(frame_stack), grid
        bound = 1.0 if env.config.state_norm else np.inf
        observation_space = spaces.Box(-bound, bound, (self.k * env.state_dim,), np.float32)
        action_space = spaces.Discrete(grid.n) if grid is not None else spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.rewards: list[float] = []
        self._history: np.ndarray | None = None
        self._actions: np.ndarray | None = None
        super().__init__(env.batch_size, observation_space, action_space)

    def reset(self) -> np.ndarray:
        seed = self._seeds[0]  # SB3's seed(s) gives slot i the seed s + i; one sampler orders every slot's clips
        obs, _ = self.env.reset(seed=seed)
        self._reset_seeds()
        self._history = stack_states(None, obs, self.k)
        return self._history.reshape(self.num_envs, -1)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        actions = self._actions
        if self.grid is not None:
            actions = self.grid.actions(actions.reshape(-1))
        obs, reward, terminated, truncated, info = self.env.step(np.asarray(actions, np.float32))
        done = terminated | truncated
        infos: list[dict[str, Any]] = [{"TimeLimit.truncated": bool(truncated[i] and not terminated[i])}
                                       for i in range(self.num_envs)]
        if done.any():  # an ended slot's last state, stacked on its clip's history
            last = np.where(info["_final_obs"][:, None], info["final_obs"], obs)
            ended = stack_states(self._history, last, self.k).reshape(self.num_envs, -1)
            for i in np.flatnonzero(done):
                infos[i]["terminal_observation"] = ended[i]
        self._history = stack_states(self._history, obs, self.k, reset=done)
        self.rewards.extend(reward.tolist())
        return self._history.reshape(self.num_envs, -1), reward, done, infos

    def close(self) -> None:
        return None

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        method = getattr(self.env, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._indices(indices)]
