"""Registration of ``drive/DashCam-v0`` with gymnasium, light enough for gymnasium's plugin hook.

The package declares :func:`register_envs` under gymnasium's ``gymnasium.envs`` entry point, so a gymnasium that
loads environment plugins on import (the 0.x releases) knows the environment after ``pip install`` with no import
of ``drive`` at all. gymnasium 1.0 dropped that hook; there ``import drive.env`` registers it too, and
``gymnasium.make("drive.env:drive/DashCam-v0")`` imports it on demand. Only gymnasium is imported here: the
environment module (and torch) load when the environment is made.
"""

from __future__ import annotations

ENV_ID = "drive/DashCam-v0"
ENTRY_POINT = "drive.env.dashcam:DashCamEnv"


def register_envs() -> None:
    """Register the DashCam environment once (a second call is a no-op)."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(ENV_ID, entry_point=ENTRY_POINT)
