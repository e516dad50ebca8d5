"""Procedural synthetic dashcam clips with hazards, near misses, driver fixations and saliency maps.

``generate_clip`` draws one :class:`~drive.data.Clip`; ``generate_dataset`` writes whole datasets in the
``dada_small``, ``dad`` and ``dada2000`` layouts, each video with its risk, events (hazard and near-miss onset
and visible-cue frames) and kinematics (:mod:`.events`); ``load_preset`` reads ``configs/synth/<name>.yaml``.
"""

from .config import DadaSmallOutput, DadOutput, SceneConfig, SplitCounts, SynthConfig
from .generator import LAYOUTS, generate_clip, generate_dataset

__all__ = [
    "LAYOUTS",
    "DadOutput",
    "DadaSmallOutput",
    "SceneConfig",
    "SplitCounts",
    "SynthConfig",
    "generate_clip",
    "generate_dataset",
]
