"""How the agent sees: foveation, saliency networks, attention fusion and the pooled state.

* :mod:`drive.vision.foveation`: Laplacian-pyramid foveation at a fixation point, batched;
* :mod:`drive.vision.saliency`: saliency networks with one interface (MLNet, a light CNN) and their losses;
* :mod:`drive.vision.attention`: min-max normalisation, static/dynamic fusion, the pooled state, the
  observer that turns frames into states with a cache of bottom-up results.
"""

from .attention import AttentionObserver, BottomUpCache, fuse, minmax, pool_state
from .foveation import Foveator, foveate

__all__ = ["AttentionObserver", "BottomUpCache", "Foveator", "foveate", "fuse", "minmax", "pool_state"]
