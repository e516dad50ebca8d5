"""drive-train on two gloo processes (torchrun, CPU): each steps its own clips into its own replay buffer, the
gradients are averaged, the agents stay bit-identical after every update, rank 0 writes the results once, and a
resume on another number of processes is refused."""

import json

import pytest
import torch

from drive.runs.checkpoints import load_checkpoint
from drive.runs.preflight import PreflightError
from drive.training.env_learner import resume_config
from drive.training.registry import check_train, train

from ..torchrun import torchrun
from .test_rl_training import config


def test_two_processes_keep_identical_agents_and_write_once(tiny_root, tiny_saliency, tmp_path):
    run = tmp_path / "run"
    torchrun("drive.cli.train", [
        f"data.root={tiny_root}", "data.frame_interval=2", "data.synthetic_preset=null",
        f"saliency.checkpoint={tiny_saliency}", "agent.batch_size=32", "agent.updates_per_step=2",
        "agent.replay_size=5000", "train.epochs=1", "train.env_batch=2", "train.start_steps=32", "train.eval_batch=2",
        "train.check_replicas=true", "device=cpu", f"hydra.run.dir={run}"])
    results = json.loads((run / "results.json").read_text())
    epoch = results["history"][0]
    assert epoch["updates"] > 0 and epoch["replica_checks"] == epoch["updates"]  # checked after every update
    assert results["world_size"] == 2 and results["test"]["n_videos"] == 4  # test scored over every clip
    assert results["val"]["n_videos"] == 2
    payload = load_checkpoint(run / "checkpoints" / "agent_epoch_001.pt")
    loop = payload["loop"]
    assert loop["world_size"] == 2 and len(loop["ranks"]) == 2
    first, second = (r["loop"] for r in loop["ranks"])
    assert first["transitions"] == second["transitions"] > 0  # each collected its share, one slot each
    played = [{s["index"] for s in r["env"]["slots"]} for r in (first, second)]
    assert len(first["env"]["slots"]) == len(second["env"]["slots"]) == 1  # env_batch 2 over 2 processes
    assert first["buffer"]["size"] == second["buffer"]["size"] > 0
    assert not (first["buffer"]["data"]["obs"] == second["buffer"]["data"]["obs"]).all()  # their own clips
    assert played[0] and played[1]
    # rank 0 alone wrote into the run folder
    assert sorted(p.name for p in run.iterdir()) == [".hydra", "checkpoints", "config.json", "results.json",
                                                      "results.md", "run.json", "tb", "test_scores.npz", "train.log"]
    launch, = json.loads((run / "run.json").read_text())["launches"]  # how it ran: 2 gloo processes
    assert launch["world_size"] == 2 and launch["backend"] == "gloo" and launch["devices"] == ["cpu", "cpu"]
    assert len(list((run / "tb").iterdir())) == 1
    with pytest.raises(PreflightError, match="written by a run on 2 process"):
        train(resume_config(run, {"train.epochs": 2}), run)  # one process cannot continue two buffers


def test_a_run_that_cannot_split_over_the_processes_fails_before_any_compute(tiny_root, tiny_saliency):
    cfg = config(tiny_root)
    cfg.saliency.checkpoint = tiny_saliency
    cfg.train.env_batch, cfg.agent.batch_size, cfg.train.max_train_clips = 3, 33, 2
    with pytest.raises(PreflightError) as err:
        check_train(cfg, world_size=4)
    text = str(err.value)
    assert "train.env_batch=3 does not divide among 4 processes" in text
    assert "agent.batch_size=33 does not divide among 4 processes" in text
    assert "4 processes but the training split has 2 clip(s)" in text
    cfg.algo.name = "q_learning"
    with pytest.raises(PreflightError, match="runs on one process"):
        check_train(cfg, world_size=2)


@pytest.mark.slow  # three torchrun launches: about a minute on 2 cores
def test_a_two_process_run_resumes_on_two_processes_as_if_uninterrupted(tiny_root, tiny_saliency, tmp_path):
    common = [f"data.root={tiny_root}", "data.frame_interval=2", "data.synthetic_preset=null",
              f"saliency.checkpoint={tiny_saliency}", "agent.batch_size=32", "agent.updates_per_step=2",
              "agent.replay_size=5000", "train.env_batch=2", "train.start_steps=32", "train.eval_batch=2",
              "device=cpu"]
    torchrun("drive.cli.train", [*common, "train.epochs=2", f"hydra.run.dir={tmp_path / 'whole'}"])
    torchrun("drive.cli.train", [*common, "train.epochs=1", f"hydra.run.dir={tmp_path / 'cut'}"])
    torchrun("drive.cli.train", [f"resume={tmp_path / 'cut'}", "train.epochs=2", f"hydra.run.dir={tmp_path / 'cut'}"])
    whole = load_checkpoint(tmp_path / "whole" / "checkpoints" / "agent_epoch_002.pt")
    cut = load_checkpoint(tmp_path / "cut" / "checkpoints" / "agent_epoch_002.pt")
    for name, tensor in whole["agent"]["modules"].items():
        assert torch.equal(tensor, cut["agent"]["modules"][name]), name
    for a, b in zip(whole["loop"]["ranks"], cut["loop"]["ranks"], strict=True):
        assert torch.equal(a["loop"]["buffer"]["data"]["obs"], b["loop"]["buffer"]["data"]["obs"])
    assert json.loads((tmp_path / "whole" / "results.json").read_text())["test"] == \
        json.loads((tmp_path / "cut" / "results.json").read_text())["test"]
