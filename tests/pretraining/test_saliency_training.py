"""Saliency pretraining end to end on the tiny synthetic preset: learning happens, files are written."""

import json

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir

from drive.cli.train_saliency import CONFIGS, to_config
from drive.data import DataConfig, open_split
from drive.pretraining.saliency import SaliencyTrainConfig, evaluate, train_saliency
from drive.runs.checkpoints import keep_last, load_checkpoint, save_checkpoint
from drive.vision.saliency import build_saliency_model, load_saliency_checkpoint


def config(root, **overrides) -> SaliencyTrainConfig:
    cfg = SaliencyTrainConfig(data=DataConfig(root=str(root), frame_interval=3, synthetic_preset=None),
                              epochs=3, batch_frames=8, lr=3e-3)
    for key, value in overrides.items():
        setattr(cfg, key, value)
    return cfg


def test_pretraining_learns_and_writes_metrics_and_checkpoints(tiny_root, tmp_path):
    cfg = config(tiny_root)
    torch.manual_seed(cfg.seed)
    untrained = evaluate(cfg, build_saliency_model("light"), open_split(cfg.data, "validation"), "cpu")
    summary = train_saliency(cfg, tmp_path)
    history = summary["history"]
    assert history[-1]["train_loss"] < history[0]["train_loss"]
    assert summary["best"]["val"]["cc"] > untrained["cc"] + 0.1
    assert summary["best"]["val"]["kld"] < untrained["kld"]
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    for key in ("sim", "cc", "kld", "nss", "auc_judd"):
        assert isinstance(metrics["best"]["val"][key], float)
    assert metrics["best"]["val"]["n_frames_nss"] > 0  # synthetic clips have fixation points
    assert metrics["test"]["clips"] == 4 and metrics["test"]["cc"] > untrained["cc"]  # held-out test split
    ckpts = sorted(p.name for p in (tmp_path / "checkpoints").iterdir())
    assert ckpts == ["best.pt", "saliency_epoch_001.pt", "saliency_epoch_002.pt", "saliency_epoch_003.pt"]
    payload = load_checkpoint(tmp_path / "checkpoints" / "best.pt")
    assert payload["kind"] == "saliency" and payload["epoch"] == summary["best_epoch"]
    assert {"state_dict", "optimizer", "config", "code_version", "metrics"} <= set(payload)
    model = load_saliency_checkpoint(tmp_path / "checkpoints" / "best.pt")
    again = evaluate(cfg, model, open_split(cfg.data, "validation"), "cpu")
    assert again["cc"] == pytest.approx(summary["best"]["val"]["cc"], abs=1e-6)


def test_same_seed_same_numbers(tiny_root, tmp_path):
    cfg = config(tiny_root, epochs=1, max_train_clips=3)
    first = train_saliency(cfg, tmp_path / "a")["history"][0]
    second = train_saliency(cfg, tmp_path / "b")["history"][0]
    assert first["train_loss"] == second["train_loss"] and first["val"]["cc"] == second["val"]["cc"]


def test_mlnet_loss_option_trains_too(tiny_root, tmp_path):
    cfg = config(tiny_root, epochs=1, loss="mlnet", max_train_clips=2, max_val_clips=1)
    summary = train_saliency(cfg, tmp_path)
    assert np.isfinite(summary["history"][0]["train_loss"])
    with pytest.raises(ValueError, match="loss='mse' is unknown; choose one of kld_cc, mlnet"):
        train_saliency(config(tiny_root, epochs=1, loss="mse", max_train_clips=1), tmp_path / "bad")


def test_frames_not_multiple_of_8_give_a_clear_error(tiny_root, tmp_path):
    cfg = config(tiny_root, epochs=1)
    cfg.data.transform, cfg.data.size = "resize", [50, 100]
    with pytest.raises(ValueError, match="multiples of 8"):
        train_saliency(cfg, tmp_path)


def test_keep_last_and_atomic_save(tmp_path):
    for epoch in range(1, 6):
        save_checkpoint(tmp_path / f"saliency_epoch_{epoch:03d}.pt", {"kind": "saliency", "epoch": epoch})
    removed = keep_last(tmp_path, r"saliency_epoch_(\d+)\.pt", 2)
    assert [p.name for p in removed] == ["saliency_epoch_001.pt", "saliency_epoch_002.pt", "saliency_epoch_003.pt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["saliency_epoch_004.pt", "saliency_epoch_005.pt"]
    assert load_checkpoint(tmp_path / "saliency_epoch_005.pt") == {"kind": "saliency", "epoch": 5}


def test_hydra_config_composes_and_rejects_typos():
    with initialize_config_dir(config_dir=CONFIGS, version_base="1.3"):
        cfg = to_config(compose("saliency", overrides=["saliency=mlnet", "data=dada_small", "epochs=1"]))
        assert cfg.saliency.name == "mlnet" and cfg.data.size == [480, 640] and cfg.data.transform == "letterbox"
        with pytest.raises(Exception, match="epoch"):
            compose("saliency", overrides=["epoch=3"])


def test_a_split_opened_without_maps_has_the_same_frames_and_fixations(tiny_root):
    cfg = config(tiny_root)
    with_maps, without = open_split(cfg.data, "training")[0], open_split(cfg.data, "training", maps=False)[0]
    assert with_maps.saliency is not None and without.saliency is None
    assert np.array_equal(with_maps.frames, without.frames)
    assert np.array_equal(with_maps.fixations, without.fixations)
    assert np.array_equal(with_maps.fixation_mask, without.fixation_mask)
