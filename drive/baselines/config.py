"""The ``baseline`` config node: which feature anticipator, its sizes and its loss weights."""

from __future__ import annotations

from dataclasses import dataclass, fields

NAMES = ("dsa", "adalea", "ustring", "dsta")
FUSIONS = ("none", "score")


@dataclass
class BaselineConfig:
    """One feature anticipator (``configs/baseline/{dsa,adalea,ustring,dsta}.yaml``). A field a model does not
    read is named with the models that do."""

    name: str = "ustring"
    """"dsa" (DSA-RNN), "adalea" (DSA-RNN with the adaptive loss), "ustring" (UString/GCRNN) or "dsta"."""
    embed_dim: int = 256
    """dsa, adalea: width of the shared feature embedding of the frame and of every object (phi_x); ustring and
    dsta embed into ``hidden_dim``."""
    hidden_dim: int = 256
    """Width of the recurrent state (the LSTM of DSA, the graph GRU of UString, the GRU of DSTA)."""
    att_dim: int = 256
    """dsa, adalea, dsta: width of the soft attention over objects."""
    latent_dim: int = 128
    """ustring: width of each node's graph embedding z (the Bayesian predictor reads all N of them)."""
    dropout: float = 0.5
    """Dropout before the per-step predictor (and, ustring and dsta, the auxiliary video predictor)."""
    adalea_gamma: float = 1.0
    """adalea: the penalty window moves earlier by gamma times the previous epoch's validation ATTC (seconds)."""
    adalea_metric: str = "mtta"
    """adalea: the validation metric read as that ATTC (seconds; the protocol's mean time-to-accident)."""
    edge_scale: float = 1.0
    """ustring: length scale of the edge weights exp(-d^2 / scale^2), d in frame-normalised coordinates."""
    bayes_samples: int = 2
    """ustring: weight samples of the Bayesian predictor per training step (UString: 2)."""
    kl_weight: float = 1.0e-3
    """ustring: weight of the variational term (log posterior - log prior) / batches per epoch (UString: 0.001)."""
    aux_weight: float = 10.0
    """ustring, dsta: weight of the self-attention video-level cross-entropy (UString, DSTA: 10)."""
    ranking_weight: float = 10.0
    """ustring: weight of the uncertainty-ranking loss (UString: 10; 0 turns it off)."""
    temporal_window: int = 5
    """dsta: hidden states the dynamic temporal attention aggregates (DSTA: 5)."""
    fusion: str = "none"
    """dsta: "none", or "score" to average the object branch's score with a frame-only branch's (late fusion)."""
    fusion_weight: float = 0.5
    """dsta with fusion=score: weight of the object branch's score (the frame branch gets 1 - it)."""
    reference: bool = False
    """Build the network and loss as the model's reference code does, its bugs included where they change numbers
    (docs/baselines.md lists every point with the reference's file and line); false: the corrected model. The
    ``baseline=<name>_reference`` presets also set the reference's widths and training schedule."""


#: The knobs that only some models read; the others read every field. A knob set for a model that does not read
#: it is an error (it would be recorded in the run's config and change nothing).
READ_BY = {
    "embed_dim": ("dsa", "adalea"),
    "att_dim": ("dsa", "adalea", "dsta"),
    "latent_dim": ("ustring",),
    "adalea_gamma": ("adalea",),
    "adalea_metric": ("adalea",),
    "edge_scale": ("ustring",),
    "bayes_samples": ("ustring",),
    "kl_weight": ("ustring",),
    "aux_weight": ("ustring", "dsta"),
    "ranking_weight": ("ustring",),
    "temporal_window": ("dsta",),
    "fusion": ("dsta",),
    "fusion_weight": ("dsta",),
}


def config_problems(cfg: BaselineConfig) -> list[str]:
    """Everything wrong with a baseline config, as messages naming the key."""
    problems = []
    if cfg.name not in NAMES:
        problems.append(f"baseline.name={cfg.name!r} is unknown; choose one of {', '.join(NAMES)}")
    defaults = {f.name: f.default for f in fields(BaselineConfig)}
    for key, models in READ_BY.items():
        if cfg.name in NAMES and cfg.name not in models and getattr(cfg, key) != defaults[key]:
            problems.append(f"baseline.{key}={getattr(cfg, key)!r} has no effect on baseline={cfg.name}: only "
                            f"{', '.join(models)} {'reads' if len(models) == 1 else 'read'} it")
    for key in ("embed_dim", "hidden_dim", "att_dim", "latent_dim", "bayes_samples", "temporal_window"):
        if getattr(cfg, key) < 1:
            problems.append(f"baseline.{key}={getattr(cfg, key)} must be at least 1")
    if not 0 <= cfg.dropout < 1:
        problems.append(f"baseline.dropout={cfg.dropout} must be in [0, 1)")
    for key in ("adalea_gamma", "kl_weight", "aux_weight", "ranking_weight"):
        if getattr(cfg, key) < 0:
            problems.append(f"baseline.{key}={getattr(cfg, key)} must be >= 0")
    if cfg.edge_scale <= 0:
        problems.append(f"baseline.edge_scale={cfg.edge_scale} must be > 0")
    if cfg.fusion not in FUSIONS:
        problems.append(f"baseline.fusion={cfg.fusion!r} is unknown; choose one of {', '.join(FUSIONS)}")
    if not 0 <= cfg.fusion_weight <= 1:
        problems.append(f"baseline.fusion_weight={cfg.fusion_weight} must be in [0, 1]")
    if cfg.reference:
        problems += _reference_problems(cfg)
    return problems


def _reference_problems(cfg: BaselineConfig) -> list[str]:
    """What ``reference: true`` cannot build: shapes the reference code hard-codes, knobs it does not have."""
    problems = []
    if cfg.name == "dsta":
        if cfg.hidden_dim != 512 or cfg.att_dim != 512:
            problems.append(f"baseline.reference=true with dsta needs hidden_dim=512 and att_dim=512 (DSTA's "
                            f"frame_AttAggregate hard-codes a 512 x 512 weight, its attention is hidden_dim wide); "
                            f"got {cfg.hidden_dim} and {cfg.att_dim}: use baseline=dsta_reference")
        if cfg.fusion != "none":
            problems.append("baseline.reference=true with dsta has no late fusion (DSTA's code has none): "
                            "set baseline.fusion=none")
    if cfg.name == "ustring" and cfg.edge_scale != 1.0:
        problems.append(f"baseline.edge_scale={cfg.edge_scale} has no effect with baseline.reference=true (UString's "
                        "graph weighs pixel distances, exp(-d^2))")
    return problems
