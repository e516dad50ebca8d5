"""The GRU probes: features of the right kind and shape, learning on the run skeleton, resume, clear errors."""

import json
import shutil

import numpy as np
import pytest
import torch

from drive.data import DataConfig
from drive.pretraining.saliency import SaliencyModelConfig
from drive.runs.preflight import PreflightError
from drive.training.probes import (
    GRUProbe,
    ProbeConfig,
    ProbeLoop,
    ProbeSettings,
    clip_features,
    resume_probe_config,
    train_probe,
)


def config(root, saliency, **probe) -> ProbeConfig:
    return ProbeConfig(data=DataConfig(root=str(root), frame_interval=3, synthetic_preset=None),
                       saliency=SaliencyModelConfig(checkpoint=str(saliency)), probe=ProbeSettings(**probe),
                       train=ProbeLoop(epochs=4, keep_checkpoints=5))


def test_a_probe_learns_on_the_run_skeleton_and_resumes_exactly(tiny_root, tiny_saliency, tmp_path):
    whole = train_probe(config(tiny_root, tiny_saliency, batch_clips=2, lr=1e-2), tmp_path / "whole")
    losses = [h["train_loss"] for h in whole["history"]]
    assert losses[-1] < losses[0]  # it learned
    assert "auc_video" in whole["test"] and 1 <= whole["best_epoch"] <= 4
    dump = np.load(tmp_path / "whole" / "test_scores.npz")
    assert dump["scores"].shape[0] == 4 and np.isnan(dump["fixations"]).all()
    cut = config(tiny_root, tiny_saliency, batch_clips=2, lr=1e-2)
    cut.train.epochs = 2
    train_probe(cut, tmp_path / "cut")
    resumed = train_probe(resume_probe_config(tmp_path / "cut", {"train.epochs": 4}), tmp_path / "cut")
    assert [h["train_loss"] for h in resumed["history"]] == losses
    assert resumed["test"] == whole["test"]
    assert json.loads((tmp_path / "cut" / "results.json").read_text())["best_epoch"] == whole["best_epoch"]


def test_feature_kinds_differ_and_top_down_reads_the_drivers_fixation(tiny_root, tiny_saliency):
    from drive.data import open_dataset
    from drive.env import EnvConfig, make_observer
    from drive.vision.saliency import load_saliency_checkpoint

    clip = open_dataset(tiny_root, "dada_small", "testing", frame_interval=3)[0]
    model = load_saliency_checkpoint(tiny_saliency)
    bottom = clip_features(clip, make_observer(model, EnvConfig(fusion="bottom_up", cache_memory_mb=0)), "bottom_up")
    observer = make_observer(model, EnvConfig(fusion="static", rho=0.5, cache_memory_mb=0))
    top = clip_features(clip, observer, "top_down_gt")
    assert bottom.shape == top.shape == (clip.num_frames, observer.state_dim)
    assert not torch.allclose(bottom, top)
    moved = clip_features(type(clip)(**{**vars(clip), "fixations": clip.fixations[:, ::-1].copy()}), observer,
                          "top_down_gt")
    assert not torch.allclose(moved, top)  # the state follows where the drivers looked


def test_the_probe_is_causal():
    probe = GRUProbe(5, 8)
    x = torch.randn(1, 6, 5)
    y = x.clone()
    y[0, 4:] += 10.0  # change the future only
    assert torch.equal(probe(x)[0, :4], probe(y)[0, :4])


def test_preflight_names_what_a_probe_lacks(tiny_root, tmp_path):
    cfg = config(tiny_root, tmp_path / "none.pt", features="kinematik")
    cfg.saliency.checkpoint = None
    with pytest.raises(PreflightError) as caught:
        train_probe(cfg, tmp_path)
    text = str(caught.value)
    assert "probe.features='kinematik' is unknown" in text and "saliency.checkpoint is required" in text


def test_the_kinematics_probe_with_onset_labels_needs_no_saliency_network(tiny_root, tmp_path):
    cfg = config(tiny_root, "unused", features="kinematics", labels="onset", batch_clips=2, lr=1e-2)
    cfg.saliency.checkpoint, cfg.train.epochs = None, 2
    summary = train_probe(cfg, tmp_path)
    assert summary["history"][-1]["train_loss"] < summary["history"][0]["train_loss"]
    dump = np.load(tmp_path / "test_scores.npz")
    assert {"onsets", "cues", "near_miss_onsets"} <= set(dump.files)  # the oracles can score the same clips
    assert ((dump["onsets"] >= 0) == (dump["labels"] == 1)).all()


def test_drive_eval_scores_a_probe_dump_beside_the_oracles(tiny_root, tiny_saliency, tmp_path):
    from drive.evaluation.report import evaluate_dump, load_dump

    cfg = config(tiny_root, tiny_saliency)
    cfg.train.epochs = 1
    train_probe(cfg, tmp_path)
    results = evaluate_dump(load_dump(tmp_path / "test_scores.npz"), ["corrected"], ["random", "onset_oracle"])
    assert {"model", "random", "onset_oracle"} <= set(results)
    assert "fixation_distance" not in results["model"]["corrected"]  # a probe has no fixations to score


def test_a_clip_without_kinematics_in_any_split_is_refused_before_compute(tiny_root, tmp_path):
    root = shutil.copytree(tiny_root, tmp_path / "data")
    missing = sorted((root / "testing" / "kinematics").glob("*/*_kinematics.npy"))[-1]
    missing.unlink()
    with pytest.raises(PreflightError) as err:
        train_probe(config(root, "unused", features="kinematics"), tmp_path / "run")
    assert f"{missing}: no such file, but 3 of the 4 clips of split 'testing' have their kinematics file" in str(
        err.value)  # the data check's, before the probe's own
    assert not (tmp_path / "run").exists() or not (tmp_path / "run" / "checkpoints").exists()
