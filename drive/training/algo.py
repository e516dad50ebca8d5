"""Which learner ``drive-train`` runs: the ``algo`` config group's schema."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..agent.tabular import TabularConfig

SB3_CLASSES = {"ppo": "PPO", "td3": "TD3", "sac_sb3": "SAC", "dqn": "DQN"}
"""``algo.name`` -> the Stable-Baselines3 class (:mod:`drive.training.sb3`)."""
ALGOS = ("sac_drive", "q_learning", "sarsa", *SB3_CLASSES)


@dataclass
class SB3Config:
    """Stable-Baselines3 learner settings (``algo.sb3``); the rest are SB3's defaults."""

    frame_stack: int = 1
    """k: the policy sees the last k states, concatenated (1: the current state only)."""
    net_arch: list[int] = field(default_factory=lambda: [64, 64])
    """Hidden layers of the policy and value networks (DRIVE's heads are 64 wide)."""
    learning_rate: float = 3e-4
    batch_size: int = 64
    gamma: float = 0.99
    learning_starts: int = 256
    """Off-policy learners (TD3, SAC, DQN): random transitions before the first update."""
    buffer_size: int = 100_000
    n_steps: int = 256
    """PPO: transitions per rollout (a multiple of batch_size is best)."""
    score_bins: int = 5
    """DQN: accident score levels of the action grid."""
    grid: list[int] = field(default_factory=lambda: [3, 3])
    """DQN: fixation choices (columns, rows)."""

    def __post_init__(self) -> None:
        if self.frame_stack < 1:
            raise ValueError(f"algo.sb3.frame_stack must be >= 1, got {self.frame_stack}")


@dataclass
class AlgoConfig:
    """Which learner ``drive-train`` runs (the ``algo`` config group)."""

    name: str = "sac_drive"
    """sac_drive: DRIVE's agent (the ``agent`` group: sac_rae and its ablations, reinforce). q_learning, sarsa:
    tabular learners on a k-means codebook of the state and a grid of discrete actions (``algo.tabular``;
    :mod:`drive.training.tabular`). ppo, td3, sac_sb3, dqn: Stable-Baselines3's (``algo.sb3``;
    :mod:`drive.training.sb3`)."""
    tabular: TabularConfig = field(default_factory=TabularConfig)
    sb3: SB3Config = field(default_factory=SB3Config)
