"""drive-train-baseline: the feature anticipators on the shared run skeleton (run files, selection on
validation, a score dump drive-eval reads, exact resume, faults reported before compute)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from drive.baselines import BaselineConfig, config_problems
from drive.cli._hydra import to_schema
from drive.cli.train_baseline import CONFIGS  # registers the schema
from drive.evaluation.protocols import evaluate
from drive.inference.predict import load_run
from drive.runs.checkpoints import load_checkpoint
from drive.runs.preflight import PreflightError
from drive.training.anticipators import (
    BaselineLoop,
    BaselineRunConfig,
    FeatureDataConfig,
    held_out,
    resume_baseline_config,
    train_baseline,
)

from ..baselines.builders import small, write_feature_dataset, write_feature_split


@pytest.fixture(scope="module")
def features(tmp_path_factory):
    return write_feature_dataset(tmp_path_factory.mktemp("features"), train=16, val=6, test=6)


def config(root, name="ustring", epochs=2, **data) -> BaselineRunConfig:
    return BaselineRunConfig(data=FeatureDataConfig(root=str(root), **data),
                             baseline=BaselineConfig(name=name, **small(name)),
                             train=BaselineLoop(epochs=epochs, batch_clips=4, lr=5e-3))


@pytest.mark.parametrize("name", ["ustring", "adalea"])
def test_a_baseline_trains_and_writes_the_run_files(name, features, tmp_path):
    summary = train_baseline(config(features, name), tmp_path)
    assert [h["epoch"] for h in summary["history"]] == [1, 2]
    results = json.loads((tmp_path / "results.json").read_text())
    assert {"auc_video", "tta_fpr10", "mtta"} <= set(results["test"])
    dump = np.load(tmp_path / "test_scores.npz")
    assert len(dump["labels"]) == 6 and sorted(set(dump["labels"].tolist())) == [0, 1]
    scores = [row[:n] for row, n in zip(dump["scores"], dump["lengths"], strict=True)]
    again = evaluate(scores, dump["labels"], dump["toas"], dump["fps"], protocol="corrected")
    assert again["auc_video"] == pytest.approx(results["test"]["auc_video"])  # the dump is what was scored
    best = load_checkpoint(tmp_path / "checkpoints" / "best.pt", kind="baseline")
    assert best["feature_dim"] == 8 and best["num_objects"] == 3 and best["baseline_config"]["name"] == name
    with pytest.raises(ValueError, match="a checkpoint of drive-train-baseline"):
        load_run(tmp_path / "checkpoints" / "best.pt")  # drive-eval --checkpoint and drive-predict read agents only
    if name == "adalea":  # the penalty window follows the previous epoch's validation ATTC
        first, second = summary["history"]
        assert first["adalea_attc"] == 0.0 and second["adalea_attc"] == pytest.approx(first["val"]["mtta"])


def test_a_resumed_baseline_run_ends_with_the_numbers_of_an_uninterrupted_one(features, tmp_path):
    whole = train_baseline(config(features, "dsta", epochs=3), tmp_path / "whole")
    train_baseline(config(features, "dsta", epochs=1), tmp_path / "part")
    resumed = train_baseline(resume_baseline_config(tmp_path / "part", {"train.epochs": 3}), tmp_path / "part")
    assert resumed["history"] == whole["history"] and resumed["test"] == whole["test"]


def test_without_a_validation_split_a_tenth_of_training_is_held_out(features, tmp_path):
    labels = np.array([0, 1] * 10)
    picked = held_out(labels, 0.1)
    assert len(picked) == 2 and set(labels[picked]) == {0, 1}  # every 10th of each class: one each
    assert len(held_out(labels, 0.25)) == 6
    summary = train_baseline(config(features, "dsa", epochs=1, val_split=None, val_from_train=0.25), tmp_path)
    assert summary["history"][0]["val"]["auc_video"] is not None


def test_the_baseline_group_composes():
    with initialize_config_dir(config_dir=CONFIGS, version_base="1.3"):
        for name in ("dsa", "adalea", "ustring", "dsta"):
            cfg = to_schema(BaselineRunConfig, compose("baseline", overrides=[f"baseline={name}"]))
            assert cfg.baseline.name == name
        cfg = to_schema(BaselineRunConfig, compose("baseline", overrides=["baseline=dsta", "baseline.fusion=score"]))
    assert cfg.baseline.fusion == "score" and cfg.train.protocol == "corrected"


def test_faults_are_reported_before_any_compute(features, tmp_path):
    bad = config(features, "gcn")
    bad.train.select_metric = "auc_frames"
    bad.baseline.dropout = 1.5
    with pytest.raises(PreflightError) as err:
        train_baseline(bad, tmp_path / "a")
    message = str(err.value)
    assert "baseline.name='gcn' is unknown" in message and "baseline.dropout=1.5" in message
    assert "train.select_metric='auc_frames'" in message
    assert not (tmp_path / "a" / "checkpoints").exists()
    with pytest.raises(PreflightError, match="no such folder"):
        train_baseline(config(tmp_path / "absent"), tmp_path / "b")
    one_class = tmp_path / "one_class"
    write_feature_dataset(one_class, train=4, val=2, test=2)
    for path in (one_class / "features" / "validation").glob("*.npz"):
        if int(np.load(path)["labels"][1]):
            path.unlink()
    with pytest.raises(PreflightError, match="validation: needs accident and normal clips"):
        train_baseline(config(one_class), tmp_path / "c")
    other = tmp_path / "other_dim"
    write_feature_dataset(other, train=4, val=2, test=2)
    write_feature_split(other, "testing", 2, seed=5, dim=6)
    with pytest.raises(PreflightError, match="the splits' features differ"):
        train_baseline(config(other), tmp_path / "d")


def test_the_documented_ccd_and_a3d_commands_run_on_the_generated_layouts(tmp_path):
    """docs/baselines.md's CCD and A3D rows, on `drive-synth synth=tiny_features` data (the validation clips held
    out of the training list), composed as the command line gives them and run for one epoch."""
    import re
    from pathlib import Path

    from drive.data.synthetic import generate_dataset
    from drive.data.synthetic.pipeline import load_preset

    generate_dataset(load_preset("tiny_features"), tmp_path / "tf")
    doc = (Path(CONFIGS).parent / "docs" / "baselines.md").read_text()
    for layout, fmt in (("ccd", "ccd_features"), ("a3d", "a3d_features")):
        command, = re.findall(rf"`(drive-train-baseline [^`]*data\.format={fmt}[^`]*)`", doc)
        args = [a.replace(f"{layout.upper()}_ROOT", str(tmp_path / "tf" / layout)) for a in command.split()[1:]]
        with initialize_config_dir(config_dir=CONFIGS, version_base="1.3"):
            cfg = to_schema(BaselineRunConfig, compose("baseline", overrides=[*args, "train.epochs=1"]))
        summary = train_baseline(cfg, tmp_path / layout)
        assert (tmp_path / layout / "results.json").is_file() and summary["test"]["n_videos"] == 2


@pytest.mark.parametrize(("preset", "lr", "scheduler", "grad_clip", "drop_last"), [
    ("dsa_reference", 1e-4, "none", 0.0, False), ("adalea_reference", 1e-4, "none", 0.0, False),
    ("ustring_reference", 5e-4, "plateau", 10.0, True), ("dsta_reference", 1e-4, "plateau", 10.0, True)])
def test_the_reference_presets_set_the_references_schedule(preset, lr, scheduler, grad_clip, drop_last):
    with initialize_config_dir(config_dir=CONFIGS, version_base="1.3"):
        cfg = to_schema(BaselineRunConfig, compose("baseline", overrides=[f"baseline={preset}"]))
    assert cfg.baseline.reference and cfg.baseline.name == preset.split("_")[0]
    assert (cfg.train.lr, cfg.train.scheduler, cfg.train.grad_clip, cfg.train.drop_last, cfg.train.epochs) == (
        lr, scheduler, grad_clip, drop_last, 30)
    assert not config_problems(cfg.baseline)
    if preset == "ustring_reference":
        assert cfg.baseline.latent_dim == 256 and cfg.train.plateau_on == "log_posterior"
    if preset == "dsta_reference":
        assert cfg.baseline.hidden_dim == 512 and cfg.baseline.aux_weight == 15.0 and cfg.train.plateau_on == "loss"


def test_the_plateau_scheduler_halves_the_rate_on_the_last_batch_value(features, tmp_path, monkeypatch):
    """ReduceLROnPlateau(0.5, patience 1) stepped once per epoch on the epoch's last batch's term: a term that
    never improves halves the rate after two epochs without a new minimum; drop_last leaves out the partial
    batch (16 clips in batches of 5: 3 batches)."""
    cfg = config(features, "dsa", epochs=4)
    cfg.train.batch_clips, cfg.train.drop_last = 5, True
    cfg.train.scheduler, cfg.train.plateau_patience, cfg.train.plateau_on = "plateau", 1, "exp"
    seen = []
    from drive.baselines.dsa import DSA

    original = DSA.losses

    def constant_last(self, batch, out, context):
        terms = original(self, batch, out, context)
        seen.append(batch.size)
        return {**terms, "exp": terms["exp"].detach() * 0 + 1.0}  # the scheduler reads 1.0 every epoch

    monkeypatch.setattr(DSA, "losses", constant_last)
    summary = train_baseline(cfg, tmp_path)
    assert seen == [5, 5, 5] * 4  # drop_last: the sixteenth clip is left out every epoch
    assert [h["lr"] for h in summary["history"]] == pytest.approx([5e-3, 5e-3, 2.5e-3, 2.5e-3])


def test_reference_faults_are_reported_before_any_compute(features, tmp_path):
    cfg = config(features, "dsta")
    cfg.baseline.reference = True
    cfg.train.scheduler, cfg.train.plateau_on = "plateau", "log_posterior"
    with pytest.raises(PreflightError) as err:
        train_baseline(cfg, tmp_path / "a")
    message = str(err.value)
    assert "needs hidden_dim=512 and att_dim=512" in message
    assert "train.plateau_on='log_posterior' is not a loss term of baseline=dsta (reference)" in message
    uneven = tmp_path / "uneven"
    write_feature_dataset(uneven, train=4, val=2, test=2)
    write_feature_split(uneven, "testing", 2, seed=5, steps=10)
    cfg = config(uneven, "ustring")
    cfg.baseline.reference = True
    with pytest.raises(PreflightError, match="clips of 10 to 12 steps, but baseline.reference=true builds ustring"):
        train_baseline(cfg, tmp_path / "b")
    assert not (tmp_path / "b" / "checkpoints").exists()
