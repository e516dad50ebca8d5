"""A run folder is one run: a new run starts only in an absent or empty folder (Hydra's record and log aside),
anything else is refused before compute with the folder and what it holds named, nothing there is touched,
``resume=`` of another app's run is refused naming that app, and ``run.json`` records how each launch ran."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from drive.data import DataConfig
from drive.pretraining.saliency import SaliencyTrainConfig, train_saliency
from drive.runs.preflight import PreflightError
from drive.runs.run_folder import claim_run_folder, folder_kind, occupants

from ..torchrun import ROOT, torchrun_env


def saliency_config(root) -> SaliencyTrainConfig:
    return SaliencyTrainConfig(data=DataConfig(root=str(root), frame_interval=3, synthetic_preset=None,
                                               test_split=None), epochs=1, max_train_clips=1, max_val_clips=1,
                               device="cpu")


def app(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], env=torchrun_env(), cwd=ROOT, capture_output=True,
                          text=True, timeout=300)


def test_only_hydra_record_and_log_may_be_there(tmp_path):
    claim_run_folder(tmp_path / "absent", "agent")
    (tmp_path / "hydra" / ".hydra").mkdir(parents=True)
    (tmp_path / "hydra" / "train.log").write_text("")
    assert occupants(tmp_path / "hydra") == []
    claim_run_folder(tmp_path / "hydra", "agent")
    user = tmp_path / "user"
    (user / "checkpoints").mkdir(parents=True)
    (user / "notes.txt").write_text("mine")
    with pytest.raises(PreflightError) as err:
        claim_run_folder(user, "agent")
    assert f"the run folder {user} is not empty (it holds checkpoints/, notes.txt)" in str(err.value)
    assert "start this run in another folder" in str(err.value)
    (tmp_path / "file").write_text("x")
    with pytest.raises(PreflightError, match="is a file"):
        claim_run_folder(tmp_path / "file", "agent")


def test_a_second_run_in_a_folder_is_refused_and_the_first_stays_as_it_was(tiny_root, tmp_path):
    run = tmp_path / "run"
    train_saliency(saliency_config(tiny_root), run)
    before = {p.relative_to(run): p.read_bytes() for p in run.rglob("*") if p.is_file()}
    with pytest.raises(PreflightError) as err:
        train_saliency(saliency_config(tiny_root), run)
    assert "it is a drive-train-saliency run: continue it with resume=" in str(err.value)
    assert {p.relative_to(run): p.read_bytes() for p in run.rglob("*") if p.is_file()} == before
    assert folder_kind(run) == "saliency"
    record = json.loads((run / "run.json").read_text())
    launch, = record["launches"]
    assert record["app"] == "drive-train-saliency" and launch["world_size"] == 1 and launch["devices"] == ["cpu"]
    assert {"command", "python", "torch", "numpy", "code_version", "machine", "started"} <= set(launch)


def test_the_apps_refuse_a_users_folder_and_another_apps_run_without_writing_there(tiny_root, tmp_path):
    user = tmp_path / "user"
    user.mkdir()
    (user / "metrics.json").write_text("mine")
    done = app("drive.cli.train_saliency", f"data.root={tiny_root}", "data.synthetic_preset=null", "epochs=1",
               f"hydra.run.dir={user}")
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr[-2000:]
    assert f"the run folder {user} is not empty (it holds metrics.json)" in done.stderr
    assert (user / "metrics.json").read_text() == "mine"
    assert not (user / ".hydra").exists()  # no Hydra record in a folder the run does not own
    run = tmp_path / "saliency_run"
    train_saliency(saliency_config(tiny_root), run)
    record = sorted(p.name for p in (run / ".hydra").iterdir()) if (run / ".hydra").exists() else []
    done = app("drive.cli.train_baseline", f"resume={run}")
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr[-2000:]
    assert f"resume={run} is a drive-train-saliency run folder, not a drive-train-baseline run" in done.stderr
    assert (sorted(p.name for p in (run / ".hydra").iterdir()) if (run / ".hydra").exists() else []) == record
    assert not list(run.glob("*.log"))
