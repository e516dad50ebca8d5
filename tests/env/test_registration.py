"""``drive/DashCam-v0`` is registered through gymnasium's plugin entry point, without importing torch."""

import subprocess
import sys

CHECK = """
import sys
from importlib import metadata
import gymnasium
if "drive/DashCam-v0" not in gymnasium.registry:  # gymnasium >= 1.0 no longer loads plugins itself
    for plugin in metadata.entry_points(group="gymnasium.envs"):
        if plugin.value.startswith("drive."):
            plugin.load()()
assert "torch" not in sys.modules, "registering must stay light"
env = gymnasium.make("drive/DashCam-v0")
obs, info = env.reset(seed=0)
assert obs.shape == env.observation_space.shape
print("ok", obs.shape)
"""


def test_the_installed_package_registers_the_env_through_the_plugin_entry_point():
    from importlib import metadata

    plugins = [p for p in metadata.entry_points(group="gymnasium.envs") if p.value.startswith("drive.")]
    assert [p.value for p in plugins] == ["drive.registration:register_envs"] and plugins[0].name == "__root__"
    done = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.startswith("ok")


def test_import_drive_stays_light():
    code = "import sys, drive, drive.registration; assert not {'torch', 'gymnasium', 'cv2'} & set(sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], timeout=60).returncode == 0
