"""The agent's configuration: the schema of ``configs/agent/*.yaml``."""

from __future__ import annotations

from dataclasses import dataclass

VARIANTS = ("sac_rae", "sac_mlp", "sl", "reinforce")


@dataclass
class AgentConfig:
    """SAC (and its variants) and REINFORCE hyper-parameters; defaults are DRIVE's ``sac_ae_mlnet``."""

    variant: str = "sac_rae"
    """sac_rae (DRIVE: a shared RAE encoder), sac_mlp (no encoder; the heads read halves of the state), sl
    (supervised losses only, no critic) or reinforce (policy gradient with a value baseline)."""
    layout: str = "drive"
    """"drive": an accident head (1 action, recurrent) and a fixation head (2 actions); "single": one head
    over every action dimension (generic gymnasium Box environments)."""
    hidden_size: int = 64
    latent_dim: int = 64
    recurrent: bool = True
    """The accident head carries an LSTM cell over the steps of a clip (drive layout)."""
    gamma: float = 0.99
    tau: float = 0.005
    """Soft target update rate."""
    lr: float = 3e-4
    lr_alpha: float = 5e-5
    alpha: float = 0.001
    """Initial temperature (the reference starts log alpha at 0 instead, B4)."""
    alpha_min: float = 1e-4
    """Floor alpha_0 of the temperature."""
    automatic_entropy_tuning: bool = True
    target_entropy: float | None = None
    """None: -|A| (minus the number of action dimensions)."""
    batch_size: int = 64
    updates_per_step: int = 4
    actor_update_interval: int = 2
    target_update_interval: int = 1
    weight_decay: float = 1e-5
    """L2 on the policy heads and the decoder (the w_0 terms of the paper)."""
    latent_lambda: float = 1e-4
    """L2 on the RAE latent."""
    beta_accident: float = 1.0
    beta_fixation: float = 10.0
    actor_rl_gradient: bool = True
    """False reproduces the reference, whose SAC actor loss is detached (B2): the policies then learn only from
    the supervised losses."""
    use_fixation: bool = True
    """False drops the fixation loss (no_fixation; DAD has no fixations). Drop the env's fixation reward too."""
    replay_size: int = 100_000
    buffer_device: str = "cpu"
    buffer_memory_mb: float = 4096.0
    """Refuse a replay buffer larger than this."""
    lr_value: float = 1e-2
    """reinforce: learning rate of the value baseline."""
    entropy_coef: float = 1e-3
    """reinforce: weight of the entropy bonus."""
    grad_clip: float = 40.0
    """reinforce: gradient-norm clip."""

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"agent variant must be one of {VARIANTS}, got {self.variant!r}")
        if self.layout not in ("drive", "single"):
            raise ValueError(f"agent layout must be 'drive' or 'single', got {self.layout!r}")
