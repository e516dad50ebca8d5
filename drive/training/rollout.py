"""Collecting transitions from the batched environment into the replay buffer.

The recurrent state stored with a transition is the one the policy saw *before* acting at s_t (the reference
stored the state after the step, B5); it restarts from zeros in every slot whose clip ended.

Two agent settings shape what is collected (both read from ``agent.config``, so the training loop passes nothing):

* ``collect`` (:func:`drive.agent.config.collection_mode`): how the actions are chosen. "auto" samples the
  tanh-Gaussian heads where their spread is learnt (SAC with its actor gradient), acts deterministically in the
  critic-free variants (sl, sl_mlp) and adds small Gaussian noise to the deterministic action under the
  detached actor: there the log-std heads never learn, and sampling them foveates at near-random points.
* ``clip_end``: how a clip's last transition is flagged. The env ends a clip with ``truncated=True`` and, having
  no next frame, gives the last state itself as the final observation. Bootstrapping through that self-loop
  makes V(s_last) = r_last / (1 - gamma): with T = 24 steps and gamma = 0.99 the last reward weighs
  gamma^23 / (1 - gamma) = 79.4 in V(s_0) against (1 - gamma^23) / (1 - gamma) = 20.6 for the 23 others
  together. "terminal" (the default, as the reference) stores ``terminated=True, truncated=False`` there,
  "no_bootstrap_last" ``terminated=True, truncated=True`` and "bootstrap" the env's flags
  (``terminated=False, truncated=True``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..agent import ReplayBuffer
from ..agent.config import collection_mode
from ..env import BatchDashCamEnv
from ..runs.workspace import NonFiniteError


@dataclass
class Rollout:
    """Where each env slot stands: its current observation, the policy's recurrent state and which episode it
    plays (an id, new for every clip a slot starts: the replay buffer links each episode's steps by it)."""

    obs: np.ndarray  # (B, D)
    hidden: tuple[torch.Tensor, torch.Tensor] | None
    info: dict
    episode: np.ndarray | None = None  # (B,) int64; None: new ids from the first step on


def start(env: BatchDashCamEnv, agent, seed: int | None = None) -> Rollout:
    obs, info = env.reset(seed=seed)
    return Rollout(obs, agent.initial_hidden(env.batch_size), info, np.arange(env.batch_size, dtype=np.int64))


def next_episodes(episode: np.ndarray, done: np.ndarray) -> np.ndarray:
    """The slots' episode ids after a step: a new id, above every id so far, for each slot whose clip ended.
    Example: ids [0, 1, 2, 3], slots 1 and 3 done -> [0, 4, 2, 5]."""
    episode = episode.copy()
    ended = np.flatnonzero(done)
    episode[ended] = episode.max() + 1 + np.arange(len(ended))
    return episode


def stored_flags(terminated: np.ndarray, truncated: np.ndarray, clip_end: str) -> tuple[np.ndarray, np.ndarray]:
    """The (terminated, truncated) flags to store for the env's flags under ``clip_end`` (AgentConfig)."""
    if clip_end == "bootstrap":
        return terminated, truncated
    if clip_end == "terminal":
        return terminated | truncated, np.zeros_like(truncated)
    if clip_end == "no_bootstrap_last":
        return terminated | truncated, truncated
    raise ValueError(f"clip_end must be 'terminal', 'no_bootstrap_last' or 'bootstrap', got {clip_end!r}")


def choose_actions(agent, obs: np.ndarray, hidden, mode: str):
    """Env actions for ``obs`` under a collection ``mode`` ("stochastic", "deterministic" or "noisy") and the
    recurrent state to carry (the same in every mode: the cell reads the state, not the chosen action)."""
    if mode not in ("stochastic", "deterministic", "noisy"):
        raise ValueError(f"collection mode must be 'stochastic', 'deterministic' or 'noisy', got {mode!r}")
    action, new_hidden = agent.act(obs, hidden, mode != "stochastic")
    if mode == "noisy":
        config = agent.config
        scale = agent.action_scale.cpu().numpy()
        bias = agent.action_bias.cpu().numpy()
        noise = torch.randn(action.shape).numpy() * config.collect_noise  # seeded by seed_everything
        action = np.clip(action + noise * scale, bias - scale, bias + scale).astype(np.float32)
    return action, new_hidden


@torch.no_grad()
def view_targets(env: BatchDashCamEnv, agent, action: np.ndarray, hidden) -> tuple[np.ndarray, np.ndarray]:
    """The fixation targets of ``agent.fixation_target: view`` for the step about to be taken with env
    ``action`` (B, 3), as the buffer stores them: (B, 2) action units and a (B,) bool mask. Call it before
    ``env.step(action)``; ``hidden`` is the recurrent state the policy carries into the next step.

    For each slot the env shows the next frame foveated at its candidate points
    (:meth:`~drive.env.BatchDashCamEnv.candidate_fixations`, the agent's own first) under the fusion weight this
    step's score sets (:meth:`~drive.env.BatchDashCamEnv.peek`); the accident head reads each view from
    ``hidden`` and the candidate whose deterministic score has the lowest anticipation loss
    (:func:`drive.agent.losses.anticipation_row_loss`) for the clip's label at the next step's time is the target.
    Ties go to the earliest candidate, so a view no better than the agent's own keeps it. The mask holds where
    the slot has a next frame and the loss is defined there (a known label; under ``post_accident_loss: false``,
    not a positive's step at or after its accident)."""
    from ..agent.losses import anticipation_row_loss
    from ..env.actions import action_to_fixation, action_to_score, fixation_to_action

    config = agent.config
    device = env.device
    act = torch.as_tensor(action, dtype=torch.float32, device=device).clamp(-1, 1)
    boxes = torch.stack([e.box for e in env.episodes])
    own = action_to_fixation(act[:, 1:], boxes)
    points = env.candidate_fixations(own, config.view_peaks)  # (B, K, 2) pixels
    states, has_next = env.peek(points, action_to_score(act[:, 0]))
    batch, count = points.shape[:2]
    repeated = None if hidden is None else tuple(h.to(agent.device).repeat_interleave(count, 0) for h in hidden)
    _, _, mean, _ = agent.policy(states.reshape(batch * count, -1).to(agent.device), repeated, deterministic=True)
    score = ((mean[:, 0] + 1) / 2).reshape(batch, count).cpu()
    episodes = env.episodes
    label = torch.tensor([e.clip.label for e in episodes])
    time = torch.tensor([(e.t + 1) / float(e.clip.fps) for e in episodes], dtype=torch.float32)
    toa = torch.tensor([e.toa / float(e.clip.fps) if e.toa >= 0 else -1.0 for e in episodes], dtype=torch.float32)
    loss, known = anticipation_row_loss(score, label[:, None], time[:, None], toa[:, None],
                                        post_accident=config.post_accident_loss)
    best = loss.argmin(dim=1)  # the first of equal losses: the agent's own point before any other
    chosen = points.cpu()[torch.arange(batch), best]
    target = fixation_to_action(chosen, boxes.cpu()).numpy().astype(np.float32)
    mask = has_next & known[:, 0].numpy()
    return target, mask


def collect_step(env: BatchDashCamEnv, agent, buffer: ReplayBuffer, rollout: Rollout,
                 deterministic: bool | None = None, random_actions: bool = False) -> tuple[Rollout, dict]:
    """Act in every slot, step the env, store the B transitions; return the new rollout state and the step info.

    The actions follow ``agent.config.collect`` unless ``deterministic`` is given (True: tanh(mean); False:
    sampled). ``random_actions`` explores uniformly (the warm-up before learning); the recurrent state still
    follows the policy, so the stored states are those the policy would have carried. The stored flags of a
    clip's last transition follow ``agent.config.clip_end``; ``info["collect"]`` names the collection used.
    """
    config = getattr(agent, "config", None)
    mode = collection_mode(config) if deterministic is None else ("deterministic" if deterministic else "stochastic")
    seen = rollout.hidden  # the state the policy sees before acting
    action, new_hidden = choose_actions(agent, rollout.obs, seen, mode)
    if random_actions:
        action = (torch.rand(action.shape) * 2 - 1).numpy()  # seeded by seed_everything
    view = None
    if getattr(config, "fixation_target", "drivers") == "view":
        view = view_targets(env, agent, action, new_hidden)  # before the step: it shows the next frame
    next_obs, reward, terminated, truncated, info = env.step(action)
    if not np.isfinite(reward).all():
        raise NonFiniteError(f"non-finite reward {reward.tolist()} from clips {info['video_id']} at steps "
                             f"{info['step'].tolist()}")
    done = terminated | truncated
    episode = rollout.episode if rollout.episode is not None else np.arange(env.batch_size, dtype=np.int64)
    # s_{t+1}'s time within the clip (at a clip's end the stored next state is the last state itself)
    step_seconds = np.array([1.0 / float(e.clip.fps) for e in env.episodes], np.float32)
    next_time = np.where(done, info["time"], info["time"] + step_seconds).astype(np.float32)
    final_obs = np.where(info["_final_obs"][:, None], info["final_obs"], next_obs)
    stored_terminated, stored_truncated = stored_flags(terminated, truncated,
                                                       getattr(config, "clip_end", "bootstrap"))
    transition = {
        "obs": rollout.obs, "action": action, "reward": reward, "next_obs": final_obs,
        "terminated": stored_terminated, "truncated": stored_truncated,
        "time": info["time"], "label": info["label"], "toa": info["toa_time"],
        "gt_fixation": info["gt_fixation_action"], "gt_fixation_mask": info["gt_fixation_mask"],
        "fixation_scale": info["fixation_scale"],
        "next_time": next_time, "episode": episode, "step": info["step"],
    }
    if view is not None:
        transition["gt_fixation"], transition["gt_fixation_mask"] = view
    if seen is not None:
        transition["hidden_h"], transition["hidden_c"] = seen
    buffer.add(transition)
    info["reward"] = reward  # the weighted reward, as stored for learning
    info["collect"] = "random" if random_actions else mode
    if new_hidden is not None and done.any():  # new clips start from a zero recurrent state
        keep = torch.as_tensor(~done, device=new_hidden[0].device, dtype=new_hidden[0].dtype)[:, None]
        new_hidden = (new_hidden[0] * keep, new_hidden[1] * keep)
    return Rollout(next_obs, new_hidden, info, next_episodes(episode, done)), info
