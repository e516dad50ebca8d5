"""The agent's configuration: the schema of ``configs/agent/*.yaml``."""

from __future__ import annotations

from dataclasses import dataclass

VARIANTS = ("sac_rae", "sac_mlp", "sl", "sl_mlp", "reinforce")
CRITIC_FREE = ("sl", "sl_mlp")
"""The variants trained by the supervised losses alone: no critic, no temperature, no RL gradient."""
CLIP_ENDS = ("terminal", "no_bootstrap_last", "bootstrap")
COLLECT_MODES = ("auto", "stochastic", "deterministic", "noisy")
FIXATION_TARGETS = ("drivers", "view")


@dataclass
class AgentConfig:
    """SAC (and its variants) and REINFORCE hyper-parameters; defaults are DRIVE's ``sac_ae_mlnet``."""

    variant: str = "sac_rae"
    """sac_rae (DRIVE: a shared RAE encoder), sac_mlp (no encoder; the heads read halves of the state), sl
    (the paper's SL row and the reference's ``pure_sl``: the RAE encoder and decoder kept and trained by the
    reconstruction loss, the heads reading its latent detached, but no critic and no temperature), sl_mlp
    (supervised losses only and no encoder either: the heads read halves of the state as in sac_mlp; "SL" as
    this project had it before, which differs from DRIVE in two components) or reinforce (policy gradient with
    a value baseline)."""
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
    post_accident_loss: bool = True
    """Keep positives' frames at or after the accident in the anticipation loss (the paper's, at full weight);
    False leaves them out (see :func:`drive.agent.losses.anticipation_loss`). The fixation loss keeps them."""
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
    clip_end: str = "terminal"
    """How the transition stored for a clip's last step is flagged (the env reports ``truncated`` there and has
    no next frame, so its ``next_obs`` is the last state itself).

    * "terminal": the clip end is an MDP termination (stored ``terminated=True``, ``truncated=False``): the
      TD target of the last transition is its reward alone, y = r. The reference does this (its ``done`` is 1
      on the last step; the paper's Eq. 15 has the (1 - d) factor).
    * "no_bootstrap_last": the last transition gets no bootstrap target (stored ``terminated=True``) but keeps
      ``truncated=True``, so a consumer that tells a time limit from an absorbing end still sees a time limit.
      For this SAC the targets are those of "terminal"; only the stored ``truncated`` flag differs.
    * "bootstrap": the clip end is a time limit and the critic bootstraps through it (stored
      ``terminated=False``, ``truncated=True``). As the next state is the last state itself, this is a
      self-loop: V(s_last) = r_last / (1 - gamma) = 100 r_last at gamma 0.99, so in V(s_0) of a T = 24 step
      clip the last reward weighs gamma^23 / (1 - gamma) = 79.4 against (1 - gamma^23) / (1 - gamma) = 20.6
      for the 23 others together (terminal: 0.79 against 20.6); at T = 30 (the bench preset's 150 frames every
      5th) 74.7 against 25.3.

    Default "terminal": a clip is the whole task (nothing after its last frame is observed, rewarded or
    scored by the metrics), so its return is the finite sum over its steps; bootstrapping would need a real
    next state, and with the stand-in self-loop it makes the last step's reward (for a positive, the fixation
    reward after the accident; for a negative, the last call's constant and its fixation reward under dense
    supervision) set most of every value. The flags only change the critic's targets: the training loop and
    the recurrent state see the env's ``truncated`` either way."""
    collect: str = "auto"
    """How the training loop's env steps choose actions (evaluation is always deterministic, tanh(mean)).

    * "stochastic": sample the tanh-Gaussian heads (SAC's behaviour policy).
    * "deterministic": tanh(mean), the action evaluation takes.
    * "noisy": tanh(mean) plus Gaussian noise of std ``collect_noise`` (action units), clipped to the box.
    * "auto": "stochastic" where the log-std heads learn (an entropy-regularised SAC actor loss with its
      gradient); otherwise the spread is never trained and sampling it foveates at near-random points that
      evaluation never visits, so: "deterministic" for the critic-free variants (sl, sl_mlp: their losses read
      labels and ground truth, never the stored action, so the only effect of the collection is which states
      are stored, and the deterministic policy's are the ones evaluation sees) and "noisy" for the detached
      actor (``actor_rl_gradient=False``: its critic fits Q(s, a) on the stored actions and shapes the encoder
      the heads read, so it needs some spread of actions around the policy's own)."""
    critic_encoder_grad: float = 1.0
    """How much of the critic's TD gradient reaches the shared encoder (sac_rae): 1 the paper's (the TD loss and
    the RAE loss train it together), 0 none (the RAE loss alone shapes the latent, as in sl, while the critic
    still reads it), values between scale it."""
    critic_privileged: bool = False
    """The critic also reads what the reward depends on and the state does not show, known at training time only
    (:func:`drive.agent.losses.privileged_inputs`: the clip's label, the time to its accident and the time
    since the clip's start). Evaluation acts with the heads alone, which never read them."""
    score_from_rl: bool = True
    """False takes the accident score out of the SAC actor term: Q reads the sampled score detached and the score
    head's log-probability leaves the entropy terms, so the score head learns from the anticipation loss alone
    while RL trains the fixation head, whose actions change what is seen. The score then has no entropy target:
    the temperature tracks the fixation head's (``target_entropy`` None: -2)."""
    sequence_length: int = 0
    """0: updates on single transitions, the recurrent state the stored one (the paper's, one-step truncated
    BPTT). N > 0: updates on runs of N consecutive steps of one clip, the accident head unrolled over them with
    the gradient flowing back through its cell (BPTT), ``batch_size // N`` runs per update."""
    burn_in: int = 0
    """With ``sequence_length`` > 0: steps before each run that the cell replays without gradient from the stored
    state of the first of them (R2D2's burn-in), so the state the run starts from is close to what the current
    weights carry; a run that reaches back to its clip's start starts from the exact zero state."""
    alpha_per_head: bool = False
    """One temperature per head (the accident score's and the fixation's), each tuned to its own entropy target
    (-1 and -2: minus its action dimensions), instead of one for the joint action."""
    collect_noise: float = 0.1
    """Std of the "noisy" collection's Gaussian, in action units ([-1, 1] per dimension; 0.1 = 5% of the
    picture's width for a fixation, well inside the fovea)."""
    fixation_target: str = "drivers"
    """What the fixation loss pulls the fixation head towards (``layout: drive``).

    * "drivers" (the paper's): the drivers' fixation of the next frame, on the steps
      ``env.fixation_supervision`` supervises.
    * "view" (beyond the paper): the view the score learner reads best. At every collected step the env shows the
      next frame foveated at a few candidate points, none of them read from ground truth
      (:meth:`drive.env.BatchDashCamEnv.candidate_fixations`: the agent's own point, the road ahead and the
      ``view_peaks`` highest peaks of the bottom-up map). The accident head scores each view from the recurrent
      state the step leaves, and the target is the candidate whose score has the lowest anticipation loss for the
      clip's label at the next step (ties: the agent's own point). No critic sits between the view and the
      fixation. The target exists on every step with a next frame whose loss is defined, and only in training:
      the label it needs is the training label (:func:`drive.training.rollout.view_targets`)."""
    view_peaks: int = 3
    """With ``fixation_target: view``: how many peaks of the next frame's bottom-up map are candidates."""

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"agent variant must be one of {VARIANTS}, got {self.variant!r}")
        if self.layout not in ("drive", "single"):
            raise ValueError(f"agent layout must be 'drive' or 'single', got {self.layout!r}")
        if self.clip_end not in CLIP_ENDS:
            raise ValueError(f"agent clip_end must be one of {CLIP_ENDS}, got {self.clip_end!r}")
        if self.collect not in COLLECT_MODES:
            raise ValueError(f"agent collect must be one of {COLLECT_MODES}, got {self.collect!r}")
        if self.fixation_target not in FIXATION_TARGETS:
            raise ValueError(f"agent fixation_target must be one of {FIXATION_TARGETS}, got {self.fixation_target!r}")
        if self.fixation_target == "view" and (self.layout != "drive" or self.variant == "reinforce"
                                               or not self.use_fixation):
            raise ValueError("agent fixation_target: view needs the fixation loss of a SAC or SL agent with "
                             f"layout: drive (got variant {self.variant!r}, layout {self.layout!r}, "
                             f"use_fixation {self.use_fixation})")
        if self.view_peaks < 0:
            raise ValueError(f"agent view_peaks must be >= 0, got {self.view_peaks}")
        if self.collect_noise < 0:
            raise ValueError(f"agent collect_noise must be >= 0, got {self.collect_noise}")
        if not 0 <= self.critic_encoder_grad <= 1:
            raise ValueError(f"agent critic_encoder_grad must be in [0, 1], got {self.critic_encoder_grad}")
        if self.sequence_length < 0 or self.burn_in < 0:
            raise ValueError(f"agent sequence_length and burn_in must be >= 0, got {self.sequence_length} and "
                             f"{self.burn_in}")
        if self.burn_in and not self.sequence_length:
            raise ValueError("agent burn_in needs sequence_length > 0 (it replays the steps before each run)")
        if self.sequence_length > self.batch_size:
            raise ValueError(f"agent sequence_length ({self.sequence_length}) must be <= batch_size "
                             f"({self.batch_size}): an update samples batch_size // sequence_length runs")


def collection_mode(config) -> str:
    """The collection ``config.collect`` names, with "auto" resolved: "stochastic", "deterministic" or "noisy".

    Reads attributes only, so a plain namespace or an OmegaConf node serves as well as an AgentConfig; a config
    without the field collects stochastically (the behaviour before the switch existed)."""
    mode = getattr(config, "collect", "stochastic")
    if mode != "auto":
        return mode
    variant = getattr(config, "variant", "sac_rae")
    if variant == "reinforce":
        return "stochastic"  # the policy gradient needs the sampled actions
    if variant in CRITIC_FREE:
        return "deterministic"
    if not getattr(config, "actor_rl_gradient", True):
        return "noisy"
    return "stochastic"
