"""drive-train algo=ppo|td3|sac_sb3|dqn: Stable-Baselines3's learners train on the tiny synthetic preset in the
DashCam environment and are scored by DRIVE's own episodes and metrics, into the same run files."""

import json

import numpy as np
import pytest

from drive.data import DataConfig
from drive.pretraining.saliency import SaliencyModelConfig
from drive.runs.checkpoints import load_checkpoint
from drive.training.algo import AlgoConfig, SB3Config
from drive.training.env_learner import LoopConfig, TrainConfig
from drive.training.registry import train

pytest.importorskip("stable_baselines3")  # the baselines extra; scripts/setup.sh installs it


def config(root, saliency, algo: str, **sb3) -> TrainConfig:
    options = {"learning_starts": 32, "batch_size": 32, "n_steps": 64, "buffer_size": 2000, **sb3}
    return TrainConfig(
        algo=AlgoConfig(name=algo, sb3=SB3Config(**options)),
        data=DataConfig(root=str(root), frame_interval=2, synthetic_preset=None),
        saliency=SaliencyModelConfig(checkpoint=saliency),
        train=LoopConfig(epochs=1, env_batch=2, eval_batch=4, max_train_clips=2, max_val_clips=2, max_test_clips=2),
    )


@pytest.mark.parametrize("algo, extra", [("ppo", {}), ("td3", {}), ("sac_sb3", {"frame_stack": 3}), ("dqn", {})])
def test_sb3_learners_train_and_write_the_run_files(algo, extra, tiny_root, tiny_saliency, tmp_path):
    summary = train(config(tiny_root, tiny_saliency, algo, **extra), tmp_path)
    record = summary["history"][0]
    assert record["env_steps"] > 0 and np.isfinite(record["train_reward"])
    results = json.loads((tmp_path / "results.json").read_text())
    assert {"auc_video", "tta_fpr10", "mtta"} <= set(results["test"])
    assert (tmp_path / "test_scores.npz").is_file()
    best = load_checkpoint(tmp_path / "checkpoints" / "best.pt")
    assert best["algo"] == algo and best["sb3_model"].dtype.is_floating_point is False
    assert best["sb3_model"].numel() > 1000  # SB3's own zip, weights included
