"""The DashCam environment (gymnasium ``drive/DashCam-v0``), its batched form, rewards and actions.

Importing this package registers the environment, so ``gymnasium.make("drive/DashCam-v0")`` works after
``import drive.env`` (or, without the import, ``gymnasium.make("drive.env:drive/DashCam-v0")``).
"""

import gymnasium

from .batch import BatchDashCamEnv
from .config import EnvConfig
from .dashcam import DashCamEnv
from .defaults import default_dataset, default_observer, make_observer

ENV_ID = "drive/DashCam-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(ENV_ID, entry_point="drive.env.dashcam:DashCamEnv")

__all__ = ["ENV_ID", "BatchDashCamEnv", "DashCamEnv", "EnvConfig", "default_dataset", "default_observer",
           "make_observer"]
