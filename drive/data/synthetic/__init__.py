"""Procedural synthetic dashcam clips with hazards, near misses, driver fixations and saliency maps.

``generate_clip`` draws one :class:`~drive.data.Clip`; ``generate_dataset`` writes whole datasets in the
``dada_small``, ``dad``, ``dada2000`` and ``ccd`` layouts, each video with its risk, events (hazard and near-miss
onset and visible-cue frames), kinematics (:mod:`.events`) and ground-truth boxes, and the feature layouts of
``ccd`` and ``a3d`` with stand-in descriptors (:mod:`.features`); ``load_preset`` reads
``configs/synth/<name>.yaml``.
"""

from .config import A3dOutput, CcdOutput, DadaSmallOutput, DadOutput, SceneConfig, SplitCounts, SynthConfig
from .generator import LAYOUTS, generate_clip, generate_dataset

__all__ = [
    "LAYOUTS",
    "A3dOutput",
    "CcdOutput",
    "DadOutput",
    "DadaSmallOutput",
    "SceneConfig",
    "SplitCounts",
    "SynthConfig",
    "generate_clip",
    "generate_dataset",
]
