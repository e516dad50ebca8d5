"""The decision half of DRIVE: networks, SAC (and its variants), REINFORCE, the replay buffer."""

from .buffer import ReplayBuffer
from .config import VARIANTS, AgentConfig
from .reinforce import ReinforceAgent
from .sac import SACAgent

__all__ = ["VARIANTS", "AgentConfig", "ReinforceAgent", "ReplayBuffer", "SACAgent", "build_agent"]


def build_agent(config: AgentConfig, obs_dim: int, action_low, action_high, device="cpu"):
    """The agent a config names: :class:`ReinforceAgent` for ``reinforce``, :class:`SACAgent` otherwise."""
    if config.variant == "reinforce":
        return ReinforceAgent(obs_dim, config, action_dim=len(action_low), device=device)
    return SACAgent(obs_dim, action_low, action_high, config, device=device)
