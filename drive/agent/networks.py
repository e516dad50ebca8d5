"""The agent's networks (DRIVE §8.1): the RAE state encoder and decoder, tanh-Gaussian policy heads (one with a
recurrent cell), and the twin Q networks. Sizes come from the config; shapes are in the docstrings."""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0


def init_weights_(module: nn.Module) -> None:
    """Xavier-uniform linear layers with zero bias; orthogonal recurrent weights with zero bias."""
    for m in module.modules():
        if isinstance(m, nn.Linear):
            nn.init.xavier_uniform_(m.weight)
            nn.init.zeros_(m.bias)
        elif isinstance(m, nn.LSTMCell):
            for name, p in m.named_parameters():
                nn.init.orthogonal_(p) if "weight" in name else nn.init.zeros_(p)


def mlp(sizes: list[int]) -> nn.Sequential:
    """Linear layers with ReLU between them (none after the last)."""
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class StateEncoder(nn.Module):
    """RAE encoder: state (B, D) -> latent (B, L) = tanh(LayerNorm(MLP(s))), shared by critic and policies."""

    def __init__(self, state_dim: int, latent_dim: int = 64):
        super().__init__()
        self.trunk = mlp([state_dim, latent_dim, latent_dim, latent_dim])
        self.norm = nn.LayerNorm(latent_dim)
        self.latent_dim = latent_dim

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.norm(self.trunk(state)))


class StateDecoder(nn.Module):
    """RAE decoder: latent (B, L) -> reconstructed state (B, D), linear output."""

    def __init__(self, latent_dim: int, state_dim: int):
        super().__init__()
        self.net = mlp([latent_dim, latent_dim, latent_dim, state_dim])

    def forward(self, latent: torch.Tensor) -> torch.Tensor:
        return self.net(latent)


class TwinQ(nn.Module):
    """Clipped double-Q: two MLPs Q_j(x, a) -> (B, 1) on the same input x (the latent or the raw state).

    The two networks are stored as one ensemble (weights stacked on a leading axis of 2) and evaluated with
    batched matrix products, so both cost one call per layer: these networks are small enough that the number of
    calls, not arithmetic, sets the update rate. Each member is initialised like an ``nn.Linear`` with
    Xavier-uniform weights and zero bias.
    """

    def __init__(self, input_dim: int, action_dim: int, hidden: int = 64):
        super().__init__()
        sizes = [input_dim + action_dim, hidden, hidden, 1]
        self.input_dim = input_dim + action_dim
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
            bound = math.sqrt(6.0 / (fan_in + fan_out))
            self.weights.append(nn.Parameter(torch.empty(2, fan_in, fan_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.zeros(2, 1, fan_out)))

    def forward(self, x: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = torch.cat([x, action], dim=1).expand(2, -1, -1)
        last = len(self.weights) - 1
        for k, (weight, bias) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = torch.baddbmm(bias, h, weight)
            if k < last:
                h = F.relu(h)
        return h[0], h[1]


def tanh_gaussian_log_prob(u: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """log pi(tanh(u)) for u ~ N(mean, exp(log_std)^2), summed over action dims -> (B, 1).

    Change of variables: log N(u) - sum log(1 - tanh(u)^2), with the stable identity
    log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)) instead of the reference's +1e-6 inside the log.
    """
    gaussian = -0.5 * ((u - mean) / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)
    log_det = 2 * (math.log(2) - u - F.softplus(-2 * u))
    return (gaussian - log_det).sum(dim=1, keepdim=True)


class GaussianHead(nn.Module):
    """A tanh-squashed Gaussian policy head, optionally recurrent (an LSTM cell after the trunk).

    ``forward(x (B, in), hidden ((B, H), (B, H)) or None)`` -> (mean (B, A), log_std (B, A), new hidden or None).
    """

    def __init__(self, input_dim: int, action_dim: int, hidden: int = 64, recurrent: bool = False):
        super().__init__()
        self.trunk = mlp([input_dim, hidden, hidden])
        self.cell = nn.LSTMCell(hidden, hidden) if recurrent else None
        self.mean = nn.Linear(hidden, action_dim)
        self.log_std = nn.Linear(hidden, action_dim)
        self.hidden_size, self.action_dim = hidden, action_dim

    @property
    def recurrent(self) -> bool:
        return self.cell is not None

    def initial_hidden(self, batch: int, device=None) -> tuple[torch.Tensor, torch.Tensor] | None:
        if not self.recurrent:
            return None
        zeros = torch.zeros(batch, self.hidden_size, device=device)
        return zeros, zeros.clone()

    def forward(self, x: torch.Tensor, hidden=None):
        features = F.relu(self.trunk(x))
        new_hidden = None
        if self.cell is not None:
            if hidden is None:
                hidden = self.initial_hidden(len(x), x.device)
            new_hidden = self.cell(features, hidden)
            features = new_hidden[0]
        log_std = self.log_std(features).clamp(LOG_STD_MIN, LOG_STD_MAX)
        return self.mean(features), log_std, new_hidden

    def sample(self, x: torch.Tensor, hidden=None, deterministic: bool = False):
        """(action in (-1, 1) (B, A), log_prob (B, 1), deterministic action tanh(mean) (B, A), new hidden)."""
        mean, log_std, new_hidden = self(x, hidden)
        if deterministic:
            u = mean
        else:
            u = mean + log_std.exp() * torch.randn_like(mean)  # reparameterised: gradients reach mean and std
        return torch.tanh(u), tanh_gaussian_log_prob(u, mean, log_std), torch.tanh(mean), new_hidden
