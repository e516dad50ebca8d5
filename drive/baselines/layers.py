"""Building blocks the feature anticipators share: masked soft attention, the two-layer heads, the temporal
self-attention aggregation of UString and DSTA, dense graph convolution and Bayes-by-backprop linear layers."""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


def masked_softmax(scores: torch.Tensor, mask: torch.Tensor, dim: int = -1) -> torch.Tensor:
    """Softmax over ``dim`` restricted to ``mask``; all zeros where the mask is empty (no division by zero)."""
    scores = scores.masked_fill(~mask, float("-inf"))
    weights = torch.softmax(scores, dim=dim)
    return torch.nan_to_num(weights, nan=0.0)


class SoftAttention(nn.Module):
    """DSA-RNN's dynamic soft attention over objects: a_j = softmax_j(w^T tanh(W h + U x_j + b)), restricted to
    the real objects. (B, H) state and (B, N, E) objects -> (B, E) attended feature and (B, N) weights."""

    def __init__(self, state_dim: int, object_dim: int, att_dim: int):
        super().__init__()
        self.from_state = nn.Linear(state_dim, att_dim, bias=False)
        self.from_object = nn.Linear(object_dim, att_dim)
        self.score = nn.Linear(att_dim, 1, bias=False)

    def forward(self, state: torch.Tensor, objects: torch.Tensor, real: torch.Tensor):
        energy = self.score(torch.tanh(self.from_state(state)[:, None] + self.from_object(objects)))[..., 0]
        weights = masked_softmax(energy, real)
        return (weights[..., None] * objects).sum(dim=1), weights


class Head(nn.Module):
    """Dropout, Linear(in, 64), ReLU, dropout, Linear(64, 2): the accident predictor of UString and DSTA."""

    def __init__(self, in_dim: int, hidden: int = 64, dropout: tuple[float, float] = (0.0, 0.0)):
        super().__init__()
        self.net = nn.Sequential(nn.Dropout(dropout[0]), nn.Linear(in_dim, hidden), nn.ReLU(),
                                 nn.Dropout(dropout[1]), nn.Linear(hidden, 2))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


class TemporalSelfAttention(nn.Module):
    """Self-attention aggregation of a clip's hidden states into one video feature (UString's and DSTA's
    auxiliary branch): features F (B, T, C) attend to each other (softmax(F F^T) F), then a learned score per step
    weighs the attended features into one (B, C) vector. The reference learns one weight per frame index, which
    fixes the clip length; a score computed from each step's feature works for clips of any length."""

    def __init__(self, dim: int):
        super().__init__()
        self.score = nn.Linear(dim, 1, bias=False)

    def forward(self, states: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        pair = states @ states.transpose(1, 2) / math.sqrt(states.shape[-1])
        attended = masked_softmax(pair, mask[:, None, :]) @ states
        weights = masked_softmax(self.score(attended)[..., 0], mask)
        return (weights[..., None] * attended).sum(dim=1)


def box_adjacency(boxes: torch.Tensor, real: torch.Tensor, scale: float = 1.0) -> torch.Tensor:
    """Normalised adjacency (..., N, N) of an object graph from box geometry (UString): edge weights
    exp(-d^2 / scale^2) between the centres of two distinct real objects, in frame-normalised coordinates, scaled
    to sum to 1 per frame; self-loops of weight 1 on every node; then D^-1/2 (A + I) D^-1/2. Padded slots keep only
    their self-loop, so they never mix into real objects.

    UString computes d in pixels, where exp(-d^2) vanishes for any two boxes a pixel apart and the graph is
    effectively empty (only padded, all-zero boxes, which coincide, get weight); normalising the coordinates
    keeps the paper's intent, nearer objects weighing more."""
    centres = torch.stack([(boxes[..., 0] + boxes[..., 2]) / 2, (boxes[..., 1] + boxes[..., 3]) / 2], dim=-1)
    distance = ((centres[..., :, None, :] - centres[..., None, :, :]) ** 2).sum(-1)
    pair = real[..., :, None] & real[..., None, :]
    eye = torch.eye(real.shape[-1], dtype=torch.bool, device=real.device)
    weights = torch.where(pair & ~eye, torch.exp(-distance / scale**2), torch.zeros_like(distance))
    total = weights.sum(dim=(-1, -2), keepdim=True)
    weights = torch.where(total > 0, weights / total.clamp(min=1e-12), weights)
    adjacency = weights + eye.to(weights.dtype)
    degree = adjacency.sum(-1).rsqrt()
    return degree[..., :, None] * adjacency * degree[..., None, :]


class DenseGCN(nn.Module):
    """Graph convolution Â X W (+ b) with a dense normalised adjacency Â (..., N, N) (Kipf and Welling)."""

    def __init__(self, in_dim: int, out_dim: int, bias: bool = True):
        super().__init__()
        self.linear = nn.Linear(in_dim, out_dim, bias=False)
        nn.init.xavier_uniform_(self.linear.weight)
        self.bias = nn.Parameter(torch.zeros(out_dim)) if bias else None

    def forward(self, x: torch.Tensor, adjacency: torch.Tensor) -> torch.Tensor:
        out = adjacency @ self.linear(x)
        return out if self.bias is None else out + self.bias


class BayesianLinear(nn.Module):
    """Bayes-by-backprop linear layer (Blundell et al. 2015), as UString uses it: a diagonal Gaussian posterior
    N(mu, softplus(rho)^2) over every weight and bias, a scale-mixture prior pi N(0, s1^2) + (1 - pi) N(0, s2^2).

    ``forward(x, sample=True)`` draws one set of weights (reparameterised) and records ``log_prior`` and
    ``log_posterior`` of that draw; ``sample=False`` uses the posterior means (deterministic)."""

    def __init__(self, in_dim: int, out_dim: int, pi: float = 0.5, sigma1: float = 1.0,
                 sigma2: float = math.exp(-6)):
        super().__init__()
        self.weight_mu = nn.Parameter(torch.empty(out_dim, in_dim).uniform_(-0.2, 0.2))
        self.weight_rho = nn.Parameter(torch.empty(out_dim, in_dim).uniform_(-5, -4))
        self.bias_mu = nn.Parameter(torch.empty(out_dim).uniform_(-0.2, 0.2))
        self.bias_rho = nn.Parameter(torch.empty(out_dim).uniform_(-5, -4))
        self.pi, self.sigma1, self.sigma2 = pi, sigma1, sigma2
        self.log_prior = torch.zeros(())
        self.log_posterior = torch.zeros(())

    def _prior(self, value: torch.Tensor) -> torch.Tensor:
        one = -0.5 * (value / self.sigma1) ** 2 - math.log(self.sigma1 * math.sqrt(2 * math.pi))
        two = -0.5 * (value / self.sigma2) ** 2 - math.log(self.sigma2 * math.sqrt(2 * math.pi))
        return torch.logaddexp(one + math.log(self.pi), two + math.log(1 - self.pi)).sum()

    @staticmethod
    def _posterior(value: torch.Tensor, mu: torch.Tensor, sigma: torch.Tensor) -> torch.Tensor:
        return (-0.5 * ((value - mu) / sigma) ** 2 - torch.log(sigma) - 0.5 * math.log(2 * math.pi)).sum()

    def forward(self, x: torch.Tensor, sample: bool = True) -> torch.Tensor:
        if not sample:
            return F.linear(x, self.weight_mu, self.bias_mu)
        w_sigma, b_sigma = F.softplus(self.weight_rho), F.softplus(self.bias_rho)
        weight = self.weight_mu + w_sigma * torch.randn_like(w_sigma)
        bias = self.bias_mu + b_sigma * torch.randn_like(b_sigma)
        self.log_prior = self._prior(weight) + self._prior(bias)
        self.log_posterior = (self._posterior(weight, self.weight_mu, w_sigma)
                              + self._posterior(bias, self.bias_mu, b_sigma))
        return F.linear(x, weight, bias)
