"""drive-train algo=q_learning|sarsa on the tiny synthetic preset: the table learns, the run skeleton writes the
same files as DRIVE's agent, and an interrupted run resumes to the same numbers."""

import json

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from drive.agent.tabular import TabularConfig
from drive.cli.train import CONFIGS, to_config
from drive.data import DataConfig
from drive.inference.predict import load_run
from drive.pretraining.saliency import SaliencyModelConfig
from drive.runs.checkpoints import load_checkpoint
from drive.runs.preflight import PreflightError
from drive.training.algo import AlgoConfig
from drive.training.env_learner import LoopConfig, TrainConfig
from drive.training.registry import train


def config(root, saliency, rule="q_learning", epochs=2) -> TrainConfig:
    return TrainConfig(
        algo=AlgoConfig(name=rule, tabular=TabularConfig(cells=8, fit_clips=4, epsilon_decay_steps=200)),
        data=DataConfig(root=str(root), frame_interval=2, synthetic_preset=None),
        saliency=SaliencyModelConfig(checkpoint=saliency),
        train=LoopConfig(epochs=epochs, env_batch=2, eval_batch=4),
    )


@pytest.mark.parametrize("rule", ["q_learning", "sarsa"])
def test_tabular_learners_train_and_write_the_run_files(rule, tiny_root, tiny_saliency, tmp_path):
    summary = train(config(tiny_root, tiny_saliency, rule), tmp_path)
    assert [h["epoch"] for h in summary["history"]] == [1, 2]
    first, last = summary["history"]
    assert last["updates"] == 2 * first["updates"] > 0 and last["epsilon"] < first["epsilon"]
    results = json.loads((tmp_path / "results.json").read_text())
    assert "auc_video" in results["test"] and "tta_fpr10" in results["test"]
    assert (tmp_path / "test_scores.npz").is_file() and (tmp_path / "results.md").is_file()
    best = load_checkpoint(tmp_path / "checkpoints" / "best.pt")
    assert best["algo"] == rule and best["codebook"]["centres"].shape == (8, 128)
    q = best["tabular"]["q"].numpy()
    assert q.shape == (8, 45) and np.count_nonzero(q) > 0  # the table moved
    with pytest.raises(ValueError, match=f"algo={rule}; this reads DRIVE's agent"):
        load_run(tmp_path / "checkpoints" / "best.pt")


def test_a_resumed_tabular_run_ends_with_the_numbers_of_an_uninterrupted_one(tiny_root, tiny_saliency, tmp_path):
    whole = train(config(tiny_root, tiny_saliency), tmp_path / "whole")
    train(config(tiny_root, tiny_saliency, epochs=1), tmp_path / "part")
    resumed_cfg = config(tiny_root, tiny_saliency)
    resumed_cfg.resume = str(tmp_path / "part")
    resumed = train(resumed_cfg, tmp_path / "part")
    assert resumed["history"] == whole["history"] and resumed["test"] == whole["test"]


def test_the_algo_group_composes_and_an_unknown_learner_is_refused(tiny_root, tmp_path):
    with initialize_config_dir(config_dir=CONFIGS, version_base="1.3"):
        cfg = to_config(compose("train", overrides=["algo=sarsa", "algo.tabular.cells=16"]))
    assert cfg.algo.name == "sarsa" and cfg.algo.tabular.cells == 16 and cfg.algo.tabular.grid == [3, 3]
    bad = config(tiny_root, None)
    bad.algo.name = "ppo2"
    with pytest.raises(PreflightError, match="algo.name='ppo2' is unknown"):
        train(bad, tmp_path)


def test_more_cells_than_the_fit_clips_have_states_is_refused_before_compute(tiny_root, tiny_saliency, tmp_path):
    from drive.training.registry import check_train

    cfg = config(tiny_root, tiny_saliency)
    cfg.algo.tabular.cells, cfg.algo.tabular.fit_clips = 64, 4
    cfg.train.max_train_clips = 2  # 2 clips of 15 steps (30 frames, every 2nd)
    with pytest.raises(PreflightError, match=r"algo.tabular.cells=64: the codebook is fitted on the states of 2 "
                                             r"training clip\(s\) .* which give at most 30 distinct states"):
        check_train(cfg)
    cfg.algo.tabular.cells, cfg.train.epochs = 30, 1  # the bound is the states the fit sees: 30 cells fit
    assert train(cfg, tmp_path / "run")["history"]
