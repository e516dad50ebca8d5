"""The agent's losses, each a short function that reads like its equation (DRIVE §8.3-8.4, the paper's Eq. 11-15).

Times are in seconds. Accident scores p are in [0, 1]; fixations are compared in action coordinates [-1, 1].
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def td_target(reward, terminated, next_q1, next_q2, next_log_prob, alpha: float, gamma: float) -> torch.Tensor:
    """Clipped double-Q soft target: y = r + gamma (1 - terminated) (min(Q1', Q2') - alpha log pi(a'|s')).

    Only ``terminated`` stops the bootstrap. Whether a clip's last transition is stored as terminated is
    ``AgentConfig.clip_end`` (default "terminal": y = r there; see drive.training.rollout.collect_step).
    """
    soft_value = torch.min(next_q1, next_q2) - alpha * next_log_prob
    return reward + gamma * (1 - terminated.float()) * soft_value


def critic_loss(q1, q2, target) -> torch.Tensor:
    return F.mse_loss(q1, target) + F.mse_loss(q2, target)


def actor_loss(log_prob, q1, q2, alpha: float) -> torch.Tensor:
    """SAC policy objective: E[alpha log pi(a|s) - min_j Q_j(s, a)] with a reparameterised a ~ pi."""
    return (alpha * log_prob - torch.min(q1, q2)).mean()


def temperature_loss(log_alpha: torch.Tensor, log_prob: torch.Tensor, target_entropy: float) -> torch.Tensor:
    """J(alpha) = E[-alpha (log pi + H_0)], on log alpha for a positive alpha."""
    return -(log_alpha * (log_prob + target_entropy).detach()).mean()


PRIVILEGED_DIM = 4
TTA_SCALE = 5.0
"""Seconds: times in :func:`privileged_inputs` are divided by this (a DADA clip is 5 s)."""


def privileged_inputs(label: torch.Tensor, time: torch.Tensor, toa: torch.Tensor) -> torch.Tensor:
    """(B, 4) what the reward depends on beyond the state, for a critic at training time: [positive, negative,
    time to the accident, time since the start]. The times are in seconds / 5, the time to the accident clipped to
    [-1, 1] and 0 for a clip that is not positive. Example: a positive at t = 1 s with its accident at 3.5 s ->
    [1, 0, 0.5, 0.2]; a negative at t = 1 s -> [0, 1, 0, 0.2]; an unknown label -> [0, 0, 0, 0.2]."""
    positive = (label == 1).to(time.dtype)
    negative = (label == 0).to(time.dtype)
    to_accident = positive * torch.clamp((toa - time) / TTA_SCALE, -1.0, 1.0)
    return torch.stack([positive, negative, to_accident, time / TTA_SCALE], dim=1)


def scale_gradient(x: torch.Tensor, scale: float) -> torch.Tensor:
    """``x`` in the forward pass; ``scale`` x its gradient in the backward pass (0: detached, 1: unchanged)."""
    if scale == 1:
        return x
    if scale == 0:
        return x.detach()
    return x.detach() + scale * (x - x.detach())


def anticipation_row_loss(score: torch.Tensor, label: torch.Tensor, time: torch.Tensor, toa: torch.Tensor,
                          eps: float = 1e-6, post_accident: bool = True) -> tuple[torch.Tensor, torch.Tensor]:
    """The terms :func:`anticipation_loss` averages, one per row (broadcast over the arguments' shapes), and
    which rows it keeps (bool). Example: a positive scored 0.5 at t 2 s, toa 4.5 s: exp(-1.5) ln 2 = 0.155."""
    known = label >= 0
    if not post_accident:
        known = known & ~((label == 1) & (time >= toa))
    weight = torch.exp(-torch.clamp(toa - time - 1, min=0))
    per_row = torch.where(label == 1, -weight * torch.log(score + eps), -torch.log(1 - score + eps))
    return per_row, known.expand_as(per_row)


def anticipation_loss(score: torch.Tensor, label: torch.Tensor, time: torch.Tensor, toa: torch.Tensor,
                      eps: float = 1e-6, post_accident: bool = True) -> torch.Tensor:
    """Exponentially weighted anticipation cross-entropy (the reference's ``exp_loss``), mean over the batch.

    Positives: -w log p with w = exp(-max(0, toa - t - 1)), full weight from 1 s before the accident on (the
    reference's shift); negatives: -log(1 - p). Example: toa 4.5 s, t 2 s -> w = exp(-1.5) = 0.223.
    Rows with an unknown label (-1) are ignored; the loss is 0 when none is known. ``post_accident`` False leaves
    out a positive's rows at or after its accident (t >= toa): the paper keeps them at full weight, which
    rewards a score that only rises with time once accidents fall at different points of their clips
    (``scripts/clock_artefact.py``).
    """
    per_row, known = anticipation_row_loss(score, label, time, toa, eps, post_accident)
    if not known.any():
        return score.sum() * 0.0
    return per_row[known].mean()


def fixation_loss(predicted: torch.Tensor, target: torch.Tensor, mask: torch.Tensor,
                  scale: torch.Tensor | None = None) -> torch.Tensor:
    """Mean squared distance between predicted and ground-truth fixations (N, 2) where one exists, in coordinates
    normalised by the frame, as the fixation reward measures it. Action coordinates span 2 per side of the
    picture (the content box), hence the 1/2; ``scale`` (N, 2) = (box cols / W, box rows / H) turns the box's
    units into the frame's (None: the picture fills the frame). 0 (not NaN, B27) when no fixation exists."""
    if not mask.any():
        return predicted.sum() * 0.0
    diff = (predicted - target) / 2
    if scale is not None:
        diff = diff * scale
    return (diff**2).sum(dim=1)[mask].mean()


def rae_loss(state: torch.Tensor, reconstruction: torch.Tensor, latent: torch.Tensor,
             latent_lambda: float) -> torch.Tensor:
    """Regularised auto-encoder: reconstruction MSE + latent_lambda * mean(0.5 ||z||^2)."""
    return F.mse_loss(reconstruction, state) + latent_lambda * (0.5 * latent.pow(2).sum(dim=1)).mean()


@torch.no_grad()
def soft_update(target: torch.nn.Module, source: torch.nn.Module, tau: float) -> None:
    """theta' <- (1 - tau) theta' + tau theta, for every parameter (buffers are copied)."""
    targets, sources = list(target.parameters()), list(source.parameters())
    if len(targets) != len(sources):
        raise ValueError(f"soft_update: {len(targets)} target parameters but {len(sources)} source parameters")
    torch._foreach_lerp_(targets, sources, tau)  # one fused call instead of one per parameter
    for t, s in zip(target.buffers(), source.buffers(), strict=True):
        t.copy_(s)
