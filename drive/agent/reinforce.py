"""REINFORCE with a value baseline (the reference's ``main_reinforce``, done correctly; §14 and B21).

One recurrent tanh-Gaussian policy over all three actions [score, x, y] and a state-value baseline V(s). An
update takes whole episodes: the policy is re-run over each episode *in order* from a zero recurrent state, the
return G_t = r_t + gamma G_{t+1} is computed backwards without touching it, the advantage is G_t - V(s_t)
(baseline detached), and the loss is -E[log pi(u_t) A_t] - c H[pi] plus the supervised anticipation and
fixation losses on the deterministic outputs. The entropy is that of the Gaussian before the tanh (in closed
form; the reference's formula was wrong and penalised variance). Test-time actions are deterministic (tanh of
the mean); log-probabilities are computed in log space (no density underflow).
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from . import losses
from .config import AgentConfig
from .networks import GaussianHead, init_weights_, mlp, tanh_gaussian_log_prob


class ReinforceAgent(nn.Module):
    """``act(obs, hidden)`` while collecting; ``update(episodes) -> dict`` once episodes are complete."""

    def __init__(self, obs_dim: int, config: AgentConfig | None = None, action_dim: int = 3,
                 device: str | torch.device = "cpu"):
        super().__init__()
        self.config = cfg = config or AgentConfig(variant="reinforce")
        self.obs_dim, self.action_dim = obs_dim, action_dim
        self.policy_head = GaussianHead(obs_dim, action_dim, cfg.hidden_size, recurrent=cfg.recurrent)
        self.value = mlp([obs_dim, cfg.hidden_size, 1])
        init_weights_(self)
        self.to(device)
        self.policy_optim = torch.optim.Adam(self.policy_head.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        self.value_optim = torch.optim.Adam(self.value.parameters(), lr=cfg.lr_value)
        self.updates = 0

    @property
    def device(self) -> torch.device:
        return self.value[0].weight.device

    def initial_hidden(self, batch: int):
        return self.policy_head.initial_hidden(batch, self.device)

    @torch.no_grad()
    def act(self, obs, hidden=None, deterministic: bool = False):
        """(actions in (-1, 1) (B, 3), pre-squash samples u (B, 3) to store for the update, new hidden)."""
        state = torch.as_tensor(np.asarray(obs), dtype=torch.float32, device=self.device).reshape(-1, self.obs_dim)
        mean, log_std, new_hidden = self.policy_head(state, hidden)
        u = mean if deterministic else mean + log_std.exp() * torch.randn_like(mean)
        return torch.tanh(u).cpu().numpy(), u.cpu().numpy(), new_hidden

    def update(self, episodes: dict[str, torch.Tensor]) -> dict[str, float]:
        """One step on a batch of B complete episodes of T steps, arrays shaped (T, B, ...).

        Keys: ``obs`` (T, B, D), ``u`` (T, B, 3) as returned by :meth:`act`, ``reward`` (T, B), and for the
        supervised losses ``label`` (T, B), ``time`` (T, B), ``toa`` (T, B) in seconds and ``gt_fixation``
        (T, B, 2) in action coordinates with ``gt_fixation_mask`` (T, B) and optionally ``fixation_scale``
        (T, B, 2). Episodes of different lengths come padded to the longest, with ``mask`` (T, B) False on the
        steps after a clip's end: those steps carry no reward and enter no loss.
        """
        cfg = self.config
        ep = {k: torch.as_tensor(v, device=self.device) for k, v in episodes.items()}
        steps, batch = ep["reward"].shape
        live = ep["mask"].bool() if "mask" in ep else torch.ones(steps, batch, dtype=torch.bool, device=self.device)
        ep["reward"] = ep["reward"] * live
        returns = torch.zeros_like(ep["reward"], dtype=torch.float32)
        running = torch.zeros(batch, device=self.device)
        for t in reversed(range(steps)):  # G_t = r_t + gamma G_{t+1}; the baseline never enters it
            running = ep["reward"][t].float() + cfg.gamma * running
            returns[t] = running
        hidden = self.initial_hidden(batch)
        log_probs, entropies, means = [], [], []
        for t in range(steps):  # re-run the policy chronologically from the zero state
            mean, log_std, hidden = self.policy_head(ep["obs"][t].float(), hidden)
            log_probs.append(tanh_gaussian_log_prob(ep["u"][t].float(), mean, log_std)[:, 0])
            entropies.append((log_std + 0.5 * math.log(2 * math.pi * math.e)).sum(dim=1))
            means.append(torch.tanh(mean))
        log_prob, entropy, mean = torch.stack(log_probs), torch.stack(entropies), torch.stack(means)
        values = self.value(ep["obs"].float())[..., 0]
        advantage = returns - values.detach()
        policy_loss = -(log_prob * advantage)[live].mean() - cfg.entropy_coef * entropy[live].mean()
        total, logs = policy_loss, {"loss/actor": policy_loss.item()}
        if "label" in ep:
            keep = live.flatten()
            label = torch.where(keep, ep["label"].flatten(), -1)  # the loss ignores label -1: padding
            accident = losses.anticipation_loss((mean[..., 0].flatten() + 1) / 2, label,
                                                ep["time"].flatten().float(), ep["toa"].flatten().float(),
                                                post_accident=cfg.post_accident_loss)
            total = total + cfg.beta_accident * accident
            logs["loss/accident"] = accident.item()
            if cfg.use_fixation:
                scale = ep["fixation_scale"].reshape(-1, 2).float() if "fixation_scale" in ep else None
                fixation = losses.fixation_loss(mean[..., 1:].reshape(-1, 2), ep["gt_fixation"].reshape(-1, 2).float(),
                                                ep["gt_fixation_mask"].flatten().bool() & keep, scale)
                total = total + cfg.beta_fixation * fixation
                logs["loss/fixation"] = fixation.item()
        self.policy_optim.zero_grad(set_to_none=True)
        total.backward()
        nn.utils.clip_grad_norm_(self.policy_head.parameters(), cfg.grad_clip)
        self.policy_optim.step()
        value_loss = torch.nn.functional.mse_loss(values[live], returns[live])
        self.value_optim.zero_grad(set_to_none=True)
        value_loss.backward()
        nn.utils.clip_grad_norm_(self.value.parameters(), cfg.grad_clip)
        self.value_optim.step()
        self.updates += 1
        logs.update({"loss/policy_total": total.item(), "loss/value": value_loss.item(),
                     "train/return": returns[0].mean().item()})
        return logs

    def checkpoint(self) -> dict:
        return {"modules": self.state_dict(), "updates": self.updates,
                "optimizers": {"policy_optim": self.policy_optim.state_dict(),
                               "value_optim": self.value_optim.state_dict()}}

    def restore(self, payload: dict) -> None:
        self.load_state_dict(payload["modules"])
        self.policy_optim.load_state_dict(payload["optimizers"]["policy_optim"])
        self.value_optim.load_state_dict(payload["optimizers"]["value_optim"])
        self.updates = int(payload["updates"])
