"""Collecting transitions from the batched environment into the replay buffer.

The recurrent state stored with a transition is the one the policy saw *before* acting at s_t (the reference
stored the state after the step, B5); it restarts from zeros in every slot whose clip ended.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..agent import ReplayBuffer
from ..env import BatchDashCamEnv


class NonFiniteError(FloatingPointError):
    """A loss or a reward is NaN or infinite: the run stops (the message says where its last good checkpoint is)."""


@dataclass
class Rollout:
    """Where each env slot stands: its current observation and the policy's recurrent state."""

    obs: np.ndarray  # (B, D)
    hidden: tuple[torch.Tensor, torch.Tensor] | None
    info: dict


def start(env: BatchDashCamEnv, agent, seed: int | None = None) -> Rollout:
    obs, info = env.reset(seed=seed)
    return Rollout(obs, agent.initial_hidden(env.batch_size), info)


def collect_step(env: BatchDashCamEnv, agent, buffer: ReplayBuffer, rollout: Rollout,
                 deterministic: bool = False, random_actions: bool = False) -> tuple[Rollout, dict]:
    """Act in every slot, step the env, store the B transitions; return the new rollout state and the step info.

    ``random_actions`` explores uniformly (the warm-up before learning); the recurrent state still follows the
    policy, so the stored states are those the policy would have carried.
    """
    seen = rollout.hidden  # the state the policy sees before acting
    action, new_hidden = agent.act(rollout.obs, seen, deterministic)
    if random_actions:
        action = (torch.rand(action.shape) * 2 - 1).numpy()  # seeded by seed_everything
    next_obs, reward, terminated, truncated, info = env.step(action)
    if not np.isfinite(reward).all():
        raise NonFiniteError(f"non-finite reward {reward.tolist()} from clips {info['video_id']} at steps "
                             f"{info['step'].tolist()}")
    done = terminated | truncated
    final_obs = np.where(info["_final_obs"][:, None], info["final_obs"], next_obs)
    transition = {
        "obs": rollout.obs, "action": action, "reward": reward, "next_obs": final_obs,
        "terminated": terminated, "truncated": truncated,
        "time": info["time"], "label": info["label"], "toa": info["toa_time"],
        "gt_fixation": info["gt_fixation_action"], "gt_fixation_mask": info["gt_fixation_mask"],
        "fixation_scale": info["fixation_scale"],
    }
    if seen is not None:
        transition["hidden_h"], transition["hidden_c"] = seen
    buffer.add(transition)
    info["reward"] = reward  # the weighted reward, as stored for learning
    if new_hidden is not None and done.any():  # new clips start from a zero recurrent state
        keep = torch.as_tensor(~done, device=new_hidden[0].device, dtype=new_hidden[0].dtype)[:, None]
        new_hidden = (new_hidden[0] * keep, new_hidden[1] * keep)
    return Rollout(next_obs, new_hidden, info), info
