"""How the agent sees: foveation, saliency networks, attention fusion and the pooled state."""

from .foveation import Foveator, foveate

__all__ = ["Foveator", "foveate"]
