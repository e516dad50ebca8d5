"""Stochastic multi-task SAC (DRIVE's improved SAC, Algorithm 1), with its ablations from one config.

* ``sac_rae``: a state encoder shared by the critic and both policy heads, trained by the critic's TD loss and
  an RAE reconstruction loss; the heads read its latent detached (SAC-AE), so the actor never moves it.
* ``sac_mlp``: no encoder; the accident head reads the max-pooled half of the state, the fixation head the
  average-pooled half; the critic reads the whole state.
* ``sl``: the paper's SL row (the reference's ``pure_sl``): the RAE encoder and decoder of ``sac_rae``, trained
  by the reconstruction loss alone, with the heads reading the latent detached as in ``sac_rae``; no critic and
  no temperature, so the heads learn from the supervised losses only. "DRIVE vs SL" then differs in the critic
  (and the temperature) alone.
* ``sl_mlp``: the supervised losses only and no encoder either (the heads read the halves of the state as in
  ``sac_mlp``): SL without the RAE, two components away from DRIVE.
The actor loss is SAC's (with its gradient) plus beta_acc x the anticipation loss plus beta_fix x the fixation
loss on the deterministic heads; ``actor_rl_gradient=False`` detaches the SAC term as the reference does (B2).
In the critic-free variants and under the detached actor the log-std heads never receive a gradient; the
training loop's collection then follows ``AgentConfig.collect`` (see :func:`drive.agent.config.collection_mode`).
With ``layout="single"`` one head covers every action dimension, which makes this a plain SAC for any
gymnasium ``Box`` environment.

Beyond the paper, each a switch of :class:`~drive.agent.config.AgentConfig` (all off by default):
``critic_encoder_grad`` scales the TD gradient that reaches the shared encoder, ``critic_privileged`` lets the
critic read the label and the time to the accident, ``score_from_rl=False`` leaves the score to the supervised
loss (RL trains the fixation), ``sequence_length``/``burn_in`` update on runs of consecutive steps with BPTT
through the accident head's cell, and ``alpha_per_head`` gives each head its own temperature.
"""

from __future__ import annotations

import copy
import math
from contextlib import nullcontext

import numpy as np
import torch
from torch import nn

from . import losses
from .config import CRITIC_FREE, AgentConfig
from .networks import GaussianHead, StateDecoder, StateEncoder, TwinQ, init_weights_
from .optim import LeanAdam

Hidden = tuple[torch.Tensor, torch.Tensor] | None


def adam(params, lr: float, weight_decay: float = 0.0) -> torch.optim.Adam:
    """Adam with the fused kernel (one call per step for all tensors; tiny networks are overhead-bound) and the
    per-step bookkeeping cached (:class:`drive.agent.optim.LeanAdam`, bit for bit torch's fused Adam)."""
    return LeanAdam(params, lr=lr, weight_decay=weight_decay)


class SACAgent(nn.Module):
    """SAC with DRIVE's heads and auxiliary losses. ``update(batch) -> dict`` of the numbers to log."""

    def __init__(self, obs_dim: int, action_low, action_high, config: AgentConfig | None = None,
                 device: str | torch.device = "cpu"):
        super().__init__()
        cfg = self.config = config or AgentConfig()
        if cfg.variant == "reinforce":
            raise ValueError("variant 'reinforce' is drive.agent.ReinforceAgent, not SACAgent")
        low = torch.as_tensor(np.asarray(action_low, np.float32))
        high = torch.as_tensor(np.asarray(action_high, np.float32))
        self.register_buffer("action_scale", (high - low) / 2)
        self.register_buffer("action_bias", (high + low) / 2)
        self.obs_dim, self.action_dim = obs_dim, len(low)
        if cfg.layout == "drive" and self.action_dim != 3:
            raise ValueError(f"the drive layout needs 3 actions [score, x, y], got {self.action_dim}")
        uses_encoder = cfg.variant in ("sac_rae", "sl")  # the RAE: sl keeps it, as the reference's pure_sl
        self.encoder = StateEncoder(obs_dim, cfg.latent_dim) if uses_encoder else None
        self.decoder = StateDecoder(cfg.latent_dim, obs_dim) if uses_encoder else None
        head_inputs = self._head_input_dims()
        if cfg.layout == "drive":
            self.heads = nn.ModuleList([GaussianHead(head_inputs[0], 1, cfg.hidden_size, cfg.recurrent),
                                        GaussianHead(head_inputs[1], 2, cfg.hidden_size, False)])
        else:
            self.heads = nn.ModuleList([GaussianHead(head_inputs[0], self.action_dim, cfg.hidden_size, False)])
        self.has_critic = cfg.variant not in CRITIC_FREE
        critic_input = (cfg.latent_dim if uses_encoder else obs_dim) + (
            losses.PRIVILEGED_DIM if cfg.critic_privileged else 0)
        self.critic = TwinQ(critic_input, self.action_dim, cfg.hidden_size) if self.has_critic else None
        init_weights_(self)
        if self.has_critic:
            # Target networks start as exact copies and follow by Polyak averaging (rate tau).
            self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
            self.encoder_target = copy.deepcopy(self.encoder).requires_grad_(False) if uses_encoder else None
        # The temperature starts at its configured value (the reference starts log alpha at 0: alpha = 1, B4);
        # with alpha_per_head one per head.
        self.head_dims = [head.action_dim for head in self.heads]
        self.per_head_alpha = cfg.alpha_per_head and len(self.heads) > 1
        start = torch.full((len(self.heads),), math.log(cfg.alpha)) if self.per_head_alpha else \
            torch.tensor(math.log(cfg.alpha))
        self.log_alpha = nn.Parameter(start)
        # Which heads' log-probabilities enter the entropy terms: every head's, but the score's when the score is
        # left to the supervised loss (score_from_rl False).
        self.entropy_heads = [i for i in range(len(self.heads)) if cfg.score_from_rl or cfg.layout != "drive"
                              or i != 0]
        entropy_dims = [self.head_dims[i] for i in self.entropy_heads]
        if self.per_head_alpha:
            self.target_entropy = [-float(d) for d in self.head_dims]
        else:
            self.target_entropy = -float(sum(entropy_dims)) if cfg.target_entropy is None else cfg.target_entropy
        self.updates = 0
        self.to(device)
        self._make_optimizers()

    # -- construction ---------------------------------------------------------------------------------------

    def _head_input_dims(self) -> list[int]:
        cfg, d = self.config, self.obs_dim
        if self.encoder is not None:  # sac_rae / sl: every head reads the latent
            return [cfg.latent_dim] * (2 if cfg.layout == "drive" else 1)
        if cfg.layout == "drive":  # sac_mlp / sl_mlp: the accident head reads the max half, the fixation head the avg
            return [d // 2, d - d // 2]
        return [d]

    def _make_optimizers(self) -> None:
        cfg = self.config
        self.policy_optim = adam(self.heads.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        if self.has_critic:
            # The critic's loss also trains the shared encoder (its TD gradient is what shapes the latent).
            critic_params = list(self.critic.parameters()) + (list(self.encoder.parameters()) if self.encoder else [])
            self.critic_optim = adam(critic_params, lr=cfg.lr)
            self.alpha_optim = adam([self.log_alpha], lr=cfg.lr_alpha)
        if self.encoder is not None:
            # RAE: reconstruction trains encoder and decoder; weight decay on the decoder only (Eq. 14). Without a
            # critic (sl) this is the only loss that moves the encoder.
            self.ae_optim = adam([{"params": self.encoder.parameters()},
                                  {"params": self.decoder.parameters(), "weight_decay": cfg.weight_decay}], lr=cfg.lr)

    @property
    def device(self) -> torch.device:
        return self.log_alpha.device

    @property
    def alpha(self) -> float:
        """The temperature, never below its floor alpha_0 (with ``alpha_per_head``: the accident head's)."""
        if not self.has_critic:
            return 0.0
        return max(float(self.log_alpha.detach().reshape(-1)[0].exp()), self.config.alpha_min)

    def alphas(self) -> torch.Tensor:
        """(heads,) the temperature each head's log-probability is weighed by in the entropy terms: alpha (each
        head's own with ``alpha_per_head``), floored at alpha_0, and 0 for a head outside them."""
        value = self.log_alpha.detach().exp().clamp(min=self.config.alpha_min).expand(len(self.heads)).clone()
        keep = torch.zeros(len(self.heads), device=value.device)
        keep[self.entropy_heads] = 1.0
        return value * keep

    def entropy_term(self, log_probs: torch.Tensor) -> torch.Tensor:
        """(B, 1) sum over heads of alpha_h log pi_h for per-head log-probabilities (B, heads)."""
        return (log_probs * self.alphas()).sum(dim=1, keepdim=True)

    @property
    def recurrent(self) -> bool:
        return self.heads[0].recurrent

    def initial_hidden(self, batch: int) -> Hidden:
        """Zero recurrent state for ``batch`` new episodes (None when no head is recurrent)."""
        return self.heads[0].initial_hidden(batch, self.device)

    # -- the policy -----------------------------------------------------------------------------------------

    def _head_inputs(self, state: torch.Tensor, latent: torch.Tensor | None = None) -> list[torch.Tensor]:
        """What each head reads; ``latent`` is ``encoder(state)`` when the caller has it already."""
        if self.encoder is not None:
            if latent is None:
                latent = self.encoder(state)
            latent = latent.detach()  # SAC-AE: the actor reads the shared latent but never trains it
            return [latent] * len(self.heads)
        if self.config.layout == "drive":
            half = self.obs_dim // 2
            return [state[:, :half], state[:, half:]]
        return [state]

    def policy(self, state: torch.Tensor, hidden: Hidden = None, deterministic: bool = False,
               latent: torch.Tensor | None = None):
        """Actions in (-1, 1) (B, A), their log-probability (B, 1), the deterministic actions, the new hidden.

        ``latent``: ``encoder(state)`` if already computed (it is read detached), so it is not computed twice."""
        action, log_probs, mean, new_hidden = self.policy_per_head(state, hidden, deterministic, latent)
        return action, log_probs.sum(dim=1, keepdim=True), mean, new_hidden

    def policy_per_head(self, state: torch.Tensor, hidden: Hidden = None, deterministic: bool = False,
                        latent: torch.Tensor | None = None):
        """As :meth:`policy`, with each head's log-probability apart: (B, heads)."""
        actions, means, log_probs, new_hidden = [], [], [], None
        for i, (head, x) in enumerate(zip(self.heads, self._head_inputs(state, latent), strict=True)):
            action, lp, mean, h = head.sample(x, hidden if i == 0 else None, deterministic)
            actions.append(action)
            means.append(mean)
            log_probs.append(lp)
            new_hidden = h if i == 0 else new_hidden
        return torch.cat(actions, dim=1), torch.cat(log_probs, dim=1), torch.cat(means, dim=1), new_hidden

    @torch.no_grad()
    def act(self, obs, hidden: Hidden = None, deterministic: bool = False) -> tuple[np.ndarray, Hidden]:
        """Env actions (B, A) for observations (B, D), and the recurrent state to pass with the next call.

        Training samples (``deterministic=False``); evaluation uses tanh(mean).
        """
        state = torch.as_tensor(np.asarray(obs), dtype=torch.float32, device=self.device).reshape(-1, self.obs_dim)
        action, _, mean, new_hidden = self.policy(state, hidden, deterministic)
        chosen = mean if deterministic else action
        return (chosen * self.action_scale + self.action_bias).cpu().numpy(), new_hidden

    def to_unit(self, env_action: torch.Tensor) -> torch.Tensor:
        """Env actions -> the policy's (-1, 1) range (the buffer stores env actions)."""
        return (env_action - self.action_bias) / self.action_scale

    # -- updates --------------------------------------------------------------------------------------------

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        """One gradient step on a sampled batch; returns the losses and alpha (keys ``loss/*``, ``train/alpha``).

        ``batch``: single transitions (:meth:`ReplayBuffer.sample`), or runs of consecutive steps with their
        ``valid`` mask (:meth:`ReplayBuffer.sample_sequences`, of ``burn_in + sequence_length`` steps): the
        updates then train on each run's last ``sequence_length`` steps, the recurrent state unrolled over the
        run (:meth:`unroll`) and the actor's gradient flowing back through it."""
        batch = {k: v.to(self.device) for k, v in batch.items()}
        logs: dict[str, float] = {}
        self.updates += 1
        sequences = batch if "valid" in batch else None
        if sequences is not None:
            batch = self.trained_rows(sequences)
        if sequences is not None and self.recurrent:
            with torch.no_grad():
                hidden = self.unroll(sequences)
        else:
            hidden = self._stored_hidden(batch)
        if self.has_critic:
            logs["loss/critic"] = self._update_critic(batch, hidden)
        latent = None  # encoder(obs) with its graph, from the actor step, for the autoencoder step to reuse
        if not self.has_critic or self.updates % self.config.actor_update_interval == 0:
            if sequences is not None and self.recurrent:
                hidden = self.unroll(sequences, grad=True)  # under the critic step's new encoder, with its graph
            actor_logs, latent = self._update_actor(batch, hidden)
            logs.update(actor_logs)
        if self.has_critic and self.updates % self.config.target_update_interval == 0:
            losses.soft_update(self.critic_target, self.critic, self.config.tau)
            if self.encoder is not None:
                losses.soft_update(self.encoder_target, self.encoder, self.config.tau)
        if self.encoder is not None:
            logs["loss/autoencoder"] = self._update_autoencoder(batch["obs"], latent)
        logs["train/alpha"] = self.alpha
        if self.per_head_alpha and self.has_critic:
            logs["train/alpha_fixation"] = float(self.alphas()[1])
        return logs

    def trained_rows(self, sequences: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The rows an update on runs trains on: each run's last ``sequence_length`` steps that are valid, as a
        batch of single transitions (rows in run order)."""
        keep = sequences["valid"][:, -self._trained_steps(sequences):]
        return {k: v[:, -keep.shape[1]:][keep] for k, v in sequences.items() if k != "valid"}

    def _trained_steps(self, sequences) -> int:
        return min(self.config.sequence_length or sequences["valid"].shape[1], sequences["valid"].shape[1])

    def unroll(self, sequences: dict[str, torch.Tensor], grad: bool = False) -> Hidden:
        """The accident head's recurrent state before acting at each trained row of ``sequences`` (the rows of
        :meth:`trained_rows`), recomputed with the current weights.

        Each run starts from the state stored with its first valid step (zeros at a clip's start, so a run that
        reaches back to it gives exactly what the policy carries when it plays the clip with these weights), then
        steps the cell over the run: the burn-in steps without gradient, the trained steps with it when ``grad``
        (BPTT: the actor's loss at a step reaches the cell's earlier steps)."""
        valid = sequences["valid"]
        runs, length = valid.shape
        trained = self._trained_steps(sequences)
        obs = sequences["obs"]
        with torch.no_grad():  # the heads read the latent detached anyway
            inputs = self._head_inputs(obs.reshape(runs * length, -1))[0].reshape(runs, length, -1)
        first = valid & ~torch.cat([torch.zeros_like(valid[:, :1]), valid[:, :-1]], dim=1)
        h = c = torch.zeros(runs, self.config.hidden_size, device=obs.device)
        before = []
        for t in range(length):
            start = first[:, t, None]
            h = torch.where(start, sequences["hidden_h"][:, t], h)
            c = torch.where(start, sequences["hidden_c"][:, t], c)
            if t >= length - trained:
                before.append((h, c))
            if t == length - 1:
                break
            with nullcontext() if grad and t >= length - trained else torch.no_grad():
                new_h, new_c = self.heads[0](inputs[:, t], (h, c))[2]
            step = valid[:, t, None]
            h, c = torch.where(step, new_h, h), torch.where(step, new_c, c)
        keep = valid[:, -trained:]
        return torch.stack([b[0] for b in before], dim=1)[keep], torch.stack([b[1] for b in before], dim=1)[keep]

    def _stored_hidden(self, batch) -> Hidden:
        # The recurrent state the policy saw *before* acting at s_t (B5 is fixed in the buffer).
        if not self.recurrent:
            return None
        if "hidden_h" in batch:
            return batch["hidden_h"], batch["hidden_c"]
        return self.initial_hidden(len(batch["obs"]))

    def _critic_input(self, state: torch.Tensor, target: bool = False) -> torch.Tensor:
        encoder = self.encoder_target if target else self.encoder
        return state if encoder is None else encoder(state)

    def _with_privileged(self, x: torch.Tensor, batch, next_state: bool = False) -> torch.Tensor:
        """The critic's input: ``x`` (the latent or the state), with :func:`losses.privileged_inputs` of the
        row's s_t (or s_{t+1}) appended under ``critic_privileged``."""
        if not self.config.critic_privileged:
            return x
        time = batch["next_time"] if next_state else batch["time"]
        return torch.cat([x, losses.privileged_inputs(batch["label"], time, batch["toa"])], dim=1)

    def _update_critic(self, batch, hidden: Hidden) -> float:
        cfg = self.config
        critic_input = self._critic_input(batch["obs"])  # with its graph: the TD loss trains the encoder
        with torch.no_grad():
            next_hidden = None
            if self.recurrent:  # the hidden state after s_t is the one the policy carries into s_{t+1}
                next_hidden = self.heads[0](self._head_inputs(batch["obs"], critic_input)[0], hidden)[2]
            next_action, next_log_probs, _, _ = self.policy_per_head(batch["next_obs"], next_hidden)
            next_input = self._with_privileged(self._critic_input(batch["next_obs"], target=True), batch, True)
            next_q1, next_q2 = self.critic_target(next_input, next_action)
            target = losses.td_target(batch["reward"][:, None], batch["terminated"][:, None], next_q1, next_q2,
                                      self.entropy_term(next_log_probs), 1.0, cfg.gamma)
        if self.encoder is not None:  # critic_encoder_grad: how much of the TD gradient trains the encoder
            critic_input = losses.scale_gradient(critic_input, cfg.critic_encoder_grad)
        q1, q2 = self.critic(self._with_privileged(critic_input, batch), self.to_unit(batch["action"]))
        loss = losses.critic_loss(q1, q2, target)
        self.critic_optim.zero_grad(set_to_none=True)
        loss.backward()
        self.critic_optim.step()
        return loss.item()

    def _update_actor(self, batch, hidden: Hidden) -> tuple[dict[str, float], torch.Tensor | None]:
        """The policy (and temperature) step. Returns its logs and ``encoder(obs)`` with its graph (None without
        an encoder): this step moves neither the encoder nor what it reads, so the autoencoder step reuses it."""
        cfg, logs = self.config, {}
        latent = self.encoder(batch["obs"]) if self.encoder is not None else None
        action, log_probs, mean, _ = self.policy_per_head(batch["obs"], hidden, latent=latent)
        total = torch.zeros((), device=self.device)
        if self.has_critic:
            # the actor does not train the encoder: Q reads the latent detached
            q_input = self._with_privileged(latent.detach() if latent is not None else batch["obs"], batch)
            if not cfg.score_from_rl and cfg.layout == "drive":  # Q's gradient reaches the fixation only
                action = torch.cat([action[:, :1].detach(), action[:, 1:]], dim=1)
            self.critic.requires_grad_(False)  # Q only passes the gradient on to the action here
            q1, q2 = self.critic(q_input, action)
            self.critic.requires_grad_(True)
            rl = losses.actor_loss(self.entropy_term(log_probs), q1, q2, 1.0)
            total = total + (rl if cfg.actor_rl_gradient else rl.detach())
            logs["loss/actor"] = rl.item()
        if cfg.layout == "drive" and "label" in batch:
            score = (mean[:, 0] + 1) / 2  # the accident head's deterministic score
            accident = losses.anticipation_loss(score, batch["label"], batch["time"], batch["toa"],
                                                post_accident=cfg.post_accident_loss)
            total = total + cfg.beta_accident * accident
            logs["loss/accident"] = accident.item()
            if cfg.use_fixation:
                fixation = losses.fixation_loss(mean[:, 1:], batch["gt_fixation"], batch["gt_fixation_mask"],
                                                batch.get("fixation_scale"))
                total = total + cfg.beta_fixation * fixation
                logs["loss/fixation"] = fixation.item()
        logs["loss/policy_total"] = total.item()
        tune_alpha = self.has_critic and cfg.automatic_entropy_tuning
        objective = total
        if tune_alpha:
            # The temperature loss shares no parameter with the policy loss (alpha enters it as a number), so
            # one backward pass serves both optimizers.
            alpha_loss = self._temperature_loss(log_probs)
            objective = objective + alpha_loss
            logs["loss/alpha"] = alpha_loss.item()
            self.alpha_optim.zero_grad(set_to_none=True)
        self.policy_optim.zero_grad(set_to_none=True)
        if objective.requires_grad:
            objective.backward()
        if total.requires_grad:
            self.policy_optim.step()
        if tune_alpha:
            self.alpha_optim.step()
            with torch.no_grad():  # alpha >= alpha_0: clamp log alpha itself so the floor also holds for Adam
                self.log_alpha.clamp_(min=math.log(cfg.alpha_min))
        return logs, latent

    def _temperature_loss(self, log_probs: torch.Tensor) -> torch.Tensor:
        if self.per_head_alpha:
            return sum(losses.temperature_loss(self.log_alpha[i], log_probs[:, i], self.target_entropy[i])
                       for i in self.entropy_heads)
        entropy = log_probs[:, self.entropy_heads].sum(dim=1)
        return losses.temperature_loss(self.log_alpha, entropy, self.target_entropy)

    def _update_autoencoder(self, state: torch.Tensor, latent: torch.Tensor | None = None) -> float:
        """One RAE step; ``latent`` is ``encoder(state)`` under the current encoder when the caller has it."""
        if latent is None:
            latent = self.encoder(state)
        loss = losses.rae_loss(state, self.decoder(latent), latent, self.config.latent_lambda)
        self.ae_optim.zero_grad(set_to_none=True)
        loss.backward()
        self.ae_optim.step()
        return loss.item()

    # -- checkpoints ----------------------------------------------------------------------------------------

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        names = ["policy_optim", "critic_optim", "alpha_optim", "ae_optim"]
        return {n: getattr(self, n) for n in names if hasattr(self, n)}

    def checkpoint(self) -> dict:
        """Every network, target, optimizer, log alpha and the update counter (tensors and plain values)."""
        return {"modules": self.state_dict(), "optimizers": {n: o.state_dict() for n, o in self.optimizers().items()},
                "updates": self.updates}

    def restore(self, payload: dict) -> None:
        self.load_state_dict(payload["modules"])
        for name, optimizer in self.optimizers().items():
            optimizer.load_state_dict(payload["optimizers"][name])
        self.updates = int(payload["updates"])
