"""DRIVE's rewards (§7.5), with the reference's degenerate cases fixed (B6).

The dense anticipation reward at step t is ``w_t * XNOR(score >= threshold, label)``: positives earn the
earliness weight ``w_t = (exp(max(0, toa - t)) - 1) / (exp(toa) - 1)`` (times in seconds), 1 at the start and 0
from the accident on (``EnvConfig.earliness_horizon`` H normalises it over the last H seconds instead);
negatives earn a constant weight per correct step (the reference gives them 0 because its formula is 0 for
toa < 0, and NaN for a positive with toa = 0; here w = 0 when toa = 0). The fixation reward is
``exp(-scale * d^2)`` with d the distance between the predicted fixation and the ground truth of the *next*
frame in coordinates normalised by the frame size, and 0 where no ground truth exists; with
``fixation_supervision: paper`` also 0 unless the paper's indicator I[t > t_a] holds (:func:`fixation_indicator`).
The information reward (``EnvConfig.information_weight``, beyond the paper) pays for what the score learner makes
of the view the last fixation produced: :func:`information_reward`.
"""

from __future__ import annotations

import torch


def earliness_weight(t: torch.Tensor, toa: torch.Tensor, horizon: float | None = None) -> torch.Tensor:
    """w_t for step times ``t`` and accident times ``toa`` (seconds, same shape); 0 where toa <= 0.

    ``horizon`` None: the paper's weight, normalised over the whole clip before the accident, 1 at its first
    frame. ``horizon`` H seconds: the same exponential over the last H seconds before the accident only,
    ``expm1(toa - t) / expm1(min(H, toa))``, 1 at H seconds before the accident and 0 earlier. With the paper's
    normalisation a long clip keeps its reward where nothing can be seen yet: at toa = 6.8 s, 97% of a
    positive's weight lies more than 2 s before the accident (docs/results_bench.md, "What the runs show").
    """
    positive = toa > 0
    safe_toa = torch.where(positive, toa, torch.ones_like(toa))
    lead = torch.clamp(safe_toa - t, min=0)
    if horizon is None:
        weight = torch.expm1(lead) / torch.expm1(safe_toa)
    else:
        span = torch.clamp(safe_toa, max=horizon)
        weight = torch.where(lead <= span, torch.expm1(lead) / torch.expm1(span), torch.zeros_like(lead))
    return torch.where(positive, weight, torch.zeros_like(weight))


def anticipation_reward(score: torch.Tensor, label: torch.Tensor, t: torch.Tensor, toa: torch.Tensor,
                        threshold: float = 0.5, strict: bool = False, negative_reward: str = "constant",
                        negative_weight: float = 0.25, horizon: float | None = None) -> torch.Tensor:
    """(B,) reward for accident scores in [0, 1]; ``t``/``toa`` in seconds (toa ignored for negatives);
    ``horizon`` as in :func:`earliness_weight`."""
    alarm = score > threshold if strict else score >= threshold
    correct = (alarm == label.bool()).to(score.dtype)
    if negative_reward == "reference":
        negative = torch.zeros_like(score)
    elif negative_reward == "constant":
        negative = torch.full_like(score, negative_weight)
    else:
        raise ValueError(f"negative_reward must be 'constant' or 'reference', got {negative_reward!r}")
    weight = torch.where(label.bool(), earliness_weight(t, toa, horizon), negative)
    return weight * correct


def fixation_reward(fixation: torch.Tensor, target: torch.Tensor, valid: torch.Tensor,
                    frame_size: tuple[int, int], scale: float = 10.0) -> torch.Tensor:
    """(B,) exp(-scale * d^2), d between (B, 2) pixel points normalised by ``frame_size`` = (H, W); 0 if invalid."""
    norm = torch.tensor([frame_size[1], frame_size[0]], dtype=fixation.dtype, device=fixation.device)
    d2 = (((fixation - target) / norm) ** 2).sum(dim=1)
    return torch.exp(-scale * d2) * valid.to(fixation.dtype)


def information_reward(score: torch.Tensor, label: torch.Tensor) -> torch.Tensor:
    """(B,) ``max(-1, 1 + log2 p)``, p the probability the accident score gives the clip's label (``score`` for a
    positive, ``1 - score`` for a negative): 0 at chance (p = 0.5), 1 for a certain, correct score, -1 from
    p = 0.25 down (the floor keeps one confident mistake from outweighing a clip's worth of steps).

    The score at step t is computed on the state the fixation of step t - 1 foveated, so the reward pays that
    fixation, one step late, through the critic's bootstrap, for how much the score learner could tell from what
    it looked at. Unlike the anticipation reward, a step in the score at the threshold, it moves with every change
    in the score, and unlike the fixation reward it asks nothing of the drivers' gaze: a view earns it by making
    the label easier to read. Only the label is needed, so it exists wherever training labels do.
    """
    p = torch.where(label.bool(), score, 1 - score).clamp_min(1e-6)
    return torch.clamp(1 + torch.log2(p), min=-1.0)


FIXATION_SUPERVISION = ("dense", "paper")


def fixation_indicator(step: torch.Tensor, toa: torch.Tensor, label: torch.Tensor,
                       supervision: str = "dense") -> torch.Tensor:
    """(B,) bool: which steps may carry fixation supervision (reward and loss), before the ground truth's own mask.

    "dense": every step. "paper": the paper's I[t > t_a]: positives (label 1 with toa >= 0) at steps strictly
    after the accident step ``toa`` (``step`` and ``toa`` are step indices of the same clip, so the comparison is
    exact); negatives never.
    """
    if supervision == "dense":
        return torch.ones_like(step, dtype=torch.bool)
    if supervision == "paper":
        return (label == 1) & (toa >= 0) & (step > toa)
    raise ValueError(f"fixation_supervision must be one of {FIXATION_SUPERVISION}, got {supervision!r}")
