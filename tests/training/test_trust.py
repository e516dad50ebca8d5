"""Runs that fail before the work, resume from any point, and stop with a message that says where to go on."""

import json
import logging
import os
import shutil

import numpy as np
import pytest
import torch

from drive.agent import AgentConfig
from drive.data import DataConfig
from drive.pretraining.saliency import SaliencyModelConfig, SaliencyTrainConfig, train_saliency
from drive.runs.checkpoints import CheckpointError, load_checkpoint, save_checkpoint
from drive.runs.preflight import PreflightError
from drive.runs.workspace import epoch_checkpoints
from drive.training import env_learner, rl
from drive.training.env_learner import LoopConfig, TrainConfig, latest_checkpoint, resume_config
from drive.training.registry import train


def quick(root, saliency, **loop) -> TrainConfig:
    """A run of a few seconds: a pretrained saliency network, two training clips of 10 steps."""
    return TrainConfig(
        data=DataConfig(root=str(root), frame_interval=3, synthetic_preset=None),
        saliency=SaliencyModelConfig(checkpoint=str(saliency)),
        agent=AgentConfig(batch_size=8, updates_per_step=1, replay_size=1000),
        train=LoopConfig(**{"epochs": 1, "env_batch": 2, "start_steps": 8, "eval_batch": 4, "max_train_clips": 2,
                            **loop}),
    )


# -- preflight ------------------------------------------------------------------------------------------------


def test_preflight_reports_every_config_problem_at_once_before_any_work(tiny_root, tmp_path):
    cfg = quick(tiny_root, "unused.pt")
    cfg.saliency.checkpoint = None  # would pretrain first: the preflight must stop the run before that
    cfg.env.fusion, cfg.train.protocol, cfg.data.transform = "dynamc", "corected", "letterbx"
    with pytest.raises(PreflightError) as caught:
        train(cfg, tmp_path)
    problems = caught.value.problems
    assert any("env.fusion='dynamc' is unknown" in p for p in problems)
    assert any("train.protocol='corected' is unknown" in p for p in problems)
    assert any("data.transform='letterbx' is unknown" in p for p in problems)
    assert not (tmp_path / "saliency").exists()  # nothing was pretrained


def test_preflight_checks_the_selection_metric_against_the_protocol(tiny_root, tiny_saliency, tmp_path):
    cfg = quick(tiny_root, tiny_saliency, protocol="drive2021", select_metric="auc_videos")
    with pytest.raises(PreflightError, match=r"train.select_metric='auc_videos' is not a metric of the 'drive2021'"):
        train(cfg, tmp_path)


def test_preflight_refuses_a_single_class_validation_split(tiny_root, tiny_saliency, tmp_path):
    root = tmp_path / "data"
    shutil.copytree(tiny_root, root)
    listing = root / "validation" / "validation.txt"
    rows = [r for r in listing.read_text().splitlines() if r.split()[1] == "1"]  # positives only
    listing.write_text("\n".join(rows) + "\n")
    with pytest.raises(PreflightError, match="validation.*only positive"):
        train(quick(root, tiny_saliency), tmp_path / "run")
    assert not (tmp_path / "run" / "checkpoints").exists()


def test_preflight_names_a_saliency_checkpoint_of_the_wrong_kind(tiny_root, tiny_saliency, tmp_path):
    save_checkpoint(tmp_path / "agent.pt", {"kind": "agent"})
    with pytest.raises(PreflightError, match="agent.pt is agent checkpoint, not a saliency checkpoint"):
        train(quick(tiny_root, tmp_path / "agent.pt"), tmp_path / "run")


# -- checkpoints --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("content", "what"), [(b"", "empty file"), (b"\x00garbage" * 50, "not a readable torch"),
                                                ("truncated", "not a readable torch")])
def test_a_damaged_checkpoint_is_named_with_what_it_is(tmp_path, content, what):
    path = tmp_path / "agent_epoch_001.pt"
    if content == "truncated":
        save_checkpoint(path, {"kind": "agent", "w": torch.ones(1000)})
        path.write_bytes(path.read_bytes()[:300])
    else:
        path.write_bytes(content)
    with pytest.raises(CheckpointError, match=f"{path}: {what}"):
        load_checkpoint(path)


def test_epoch_checkpoints_sort_by_number_and_resume_skips_a_damaged_newest(tmp_path, caplog):
    folder = tmp_path / "checkpoints"
    for epoch in (2, 999, 1000):
        save_checkpoint(folder / f"agent_epoch_{epoch:03d}.pt", {"kind": "agent", "epoch": epoch})
    assert [p.name for p in epoch_checkpoints(tmp_path)] == ["agent_epoch_002.pt", "agent_epoch_999.pt",
                                                             "agent_epoch_1000.pt"]
    (folder / "agent_epoch_1000.pt").write_bytes(b"cut short")
    with caplog.at_level(logging.WARNING, logger="drive.training"):
        path, payload = latest_checkpoint(tmp_path)
    assert path.name == "agent_epoch_999.pt" and payload["epoch"] == 999
    assert "agent_epoch_1000.pt" in caplog.text and "falling back" in caplog.text


def test_resume_names_a_saliency_checkpoint_or_run_as_the_wrong_kind(tmp_path):
    save_checkpoint(tmp_path / "sal" / "checkpoints" / "saliency_epoch_001.pt", {"kind": "saliency"})
    with pytest.raises(PreflightError, match="is a saliency checkpoint file; resume takes the run folder"):
        resume_config(tmp_path / "sal" / "checkpoints" / "saliency_epoch_001.pt")
    with pytest.raises(PreflightError, match="is a drive-train-saliency run folder, not a drive-train run"):
        resume_config(tmp_path / "sal")


def test_rng_states_round_trip_and_carry_cuda_only_when_used():
    from drive.seeding import restore_rng_states, rng_states

    states = rng_states()
    first = (torch.rand(3), np.random.rand(3))  # noqa: NPY002
    restore_rng_states(states)
    assert torch.equal(torch.rand(3), first[0]) and np.array_equal(np.random.rand(3), first[1])  # noqa: NPY002
    assert ("cuda" in states) == (torch.cuda.is_available() and torch.cuda.is_initialized())


@pytest.mark.gpu
def test_cuda_rng_state_is_checkpointed_and_restored():
    from drive.seeding import restore_rng_states, rng_states

    torch.rand(1, device="cuda")
    states = rng_states()
    first = torch.rand(4, device="cuda")
    torch.rand(100, device="cuda")
    restore_rng_states(states)
    assert "cuda" in states and torch.equal(torch.rand(4, device="cuda"), first)


# -- resume -------------------------------------------------------------------------------------------------


def test_resume_applies_safe_overrides_and_refuses_the_rest(tiny_root, tiny_saliency, tmp_path):
    train(quick(tiny_root, tiny_saliency), tmp_path)
    cfg = resume_config(tmp_path, {"train.epochs": 3, "logger": {"tensorboard": False}})
    assert cfg.train.epochs == 3 and not cfg.logger.tensorboard and cfg.resume == str(tmp_path)
    with pytest.raises(PreflightError, match=r"refused: agent.lr, env.fusion \(allowed with resume: train.epochs"):
        resume_config(tmp_path, {"train.epochs": 3, "agent.lr": 0.1, "env.fusion": "static"})


def test_resume_extends_a_finished_run_and_one_without_a_buffer_refills_it(tiny_root, tiny_saliency, tmp_path,
                                                                            caplog):
    cfg = quick(tiny_root, tiny_saliency, checkpoint_buffer=False)
    train(cfg, tmp_path)
    assert load_checkpoint(tmp_path / "checkpoints" / "agent_epoch_001.pt")["loop"]["buffer"] is None
    with caplog.at_level(logging.WARNING, logger="drive.training"):
        summary = train(resume_config(tmp_path, {"train.epochs": 2}), tmp_path)
    assert [h["epoch"] for h in summary["history"]] == [1, 2]
    assert summary["history"][1]["updates"] > summary["history"][0]["updates"]  # it learned after the refill
    assert "refills through a new warm-up" in caplog.text and "not end with the numbers" in caplog.text


def test_resuming_a_finished_run_without_a_selection_metric_finishes(tiny_root, tiny_saliency, tmp_path,
                                                                     monkeypatch):
    scored = rl.score

    def without_metric(*args, **kwargs):  # the selection metric is undefined on every validation
        metrics, played = scored(*args, **kwargs)
        return {k: v for k, v in metrics.items() if k != "auc_video"}, played

    monkeypatch.setattr(rl, "score", without_metric)
    first = train(quick(tiny_root, tiny_saliency), tmp_path)
    again = train(resume_config(tmp_path), tmp_path)  # nothing left to train: straight to the test
    assert first["best_epoch"] == again["best_epoch"] == 1 and first["test"] == again["test"]


def test_a_run_killed_in_saliency_pretraining_resumes_it(tiny_root, tmp_path, monkeypatch):
    """The pretraining continues from its own last checkpoint and ends where an uninterrupted one does."""
    def cfg(epochs):
        return SaliencyTrainConfig(data=DataConfig(root=str(tiny_root), frame_interval=3, synthetic_preset=None,
                                                   test_split=None), epochs=epochs, max_train_clips=2,
                                   max_val_clips=1)

    whole = train_saliency(cfg(2), tmp_path / "whole")
    from drive.pretraining import saliency

    calls = {"n": 0}
    evaluate = saliency.evaluate

    def dies_in_epoch_two(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt  # as a kill would, after epoch 1's checkpoint
        return evaluate(*args, **kwargs)

    monkeypatch.setattr(saliency, "evaluate", dies_in_epoch_two)
    with pytest.raises(KeyboardInterrupt):
        train_saliency(cfg(2), tmp_path / "killed")
    monkeypatch.setattr(saliency, "evaluate", evaluate)
    resumed = train_saliency(cfg(2), tmp_path / "killed", resume=True)
    assert [h["epoch"] for h in resumed["history"]] == [1, 2]
    assert resumed["history"] == whole["history"]


def test_resume_before_the_first_epoch_reads_the_run_config(tiny_root, tiny_saliency, tmp_path, monkeypatch):
    cfg = quick(tiny_root, tiny_saliency)
    monkeypatch.setattr(rl, "score", lambda *a, **k: (_ for _ in ()).throw(KeyboardInterrupt))
    with pytest.raises(KeyboardInterrupt):
        train(cfg, tmp_path)  # dies at the first validation: no epoch checkpoint yet
    assert not epoch_checkpoints(tmp_path) and json.loads((tmp_path / "config.json").read_text())["seed"] == 0
    assert resume_config(tmp_path).data.root == str(tiny_root)


def test_resume_logs_into_the_run_folder(tmp_path):
    from hydra import compose, initialize_config_dir

    from drive.cli.train import CONFIGS

    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "run.json").write_text(json.dumps({"app": "drive-train", "kind": "agent"}))
    (tmp_path / "probe").mkdir()
    (tmp_path / "probe" / "run.json").write_text(json.dumps({"app": "drive-probe", "kind": "probe"}))
    (tmp_path / "best.pt").write_bytes(b"")
    with initialize_config_dir(config_dir=CONFIGS, version_base="1.3"):
        cfg = compose("train", overrides=[f"resume={tmp_path / 'old'}"], return_hydra_config=True)
        fresh = compose("train", return_hydra_config=True)
        wrong = [compose("train", overrides=[f"resume={path}"], return_hydra_config=True)
                 for path in (tmp_path / "best.pt", tmp_path / "typo", tmp_path / "probe")]
    assert cfg.hydra.run.dir == str(tmp_path / "old")
    assert fresh.hydra.run.dir.startswith("outputs/train/20")
    # a file, a mistyped path or another app's run: Hydra writes nothing there (a scratch folder takes its
    # record and log); drive-train then says what is wrong
    assert all(not w.hydra.run.dir.startswith(str(tmp_path)) and not w.hydra.run.dir.startswith("outputs")
               for w in wrong)


def test_hydra_records_a_run_only_where_it_may_write(tmp_path):
    """Hydra's .hydra/ record: a resumed run's beside the original; a new run's in an empty folder; none in a
    folder that holds anything (the app refuses to run there, and the record of the run in it stays as it was)."""
    from drive.cli._hydra import _hydra_subdir

    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "run.json").write_text(json.dumps({"app": "drive-train", "kind": "agent"}))
    (tmp_path / "empty" / ".hydra").mkdir(parents=True)
    (tmp_path / "empty" / "train.log").write_text("")
    assert _hydra_subdir(str(tmp_path / "run"), "T", "agent", str(tmp_path / "run")) == ".hydra/resume_T"
    assert _hydra_subdir(None, "T", "agent", str(tmp_path / "empty")) == ".hydra"
    assert _hydra_subdir(None, "T", "agent", str(tmp_path / "absent")) == ".hydra"
    assert _hydra_subdir(None, "T", "agent", str(tmp_path / "run")) is None
    assert _hydra_subdir(None, "T", "probe", str(tmp_path / "run")) is None


# -- stopping on non-finite numbers -----------------------------------------------------------------------


def test_a_non_finite_loss_names_the_last_good_checkpoint_file(tiny_root, tiny_saliency, tmp_path, monkeypatch):
    from drive.agent.sac import SACAgent

    update = SACAgent.update

    def fails_in_epoch_two(self, batch):
        logs = update(self, batch)
        if (tmp_path / "checkpoints" / "agent_epoch_001.pt").exists():
            logs["loss/critic"] = float("nan")
        return logs

    monkeypatch.setattr(SACAgent, "update", fails_in_epoch_two)
    with pytest.raises(FloatingPointError) as caught:
        train(quick(tiny_root, tiny_saliency, epochs=2), tmp_path)
    message = str(caught.value)
    assert "epoch 2" in message and "non-finite {'loss/critic': nan}" in message
    assert message.endswith(f"The last good checkpoint is {tmp_path / 'checkpoints' / 'agent_epoch_001.pt'}")


def test_a_non_finite_reward_stops_with_the_same_message(tiny_root, tiny_saliency, tmp_path, monkeypatch):
    from drive.env import BatchDashCamEnv

    step = BatchDashCamEnv.step

    def nan_reward(self, actions):
        out = list(step(self, actions))
        out[1] = np.full_like(out[1], np.nan)
        return tuple(out)

    monkeypatch.setattr(BatchDashCamEnv, "step", nan_reward)
    with pytest.raises(FloatingPointError, match=r"epoch 1, non-finite reward .*The last good checkpoint is none"):
        train(quick(tiny_root, tiny_saliency), tmp_path)


def test_the_logged_reward_is_the_weighted_reward():
    """train/reward (what sac_steps returns and logs) is the reward the agent learns from, weights included."""
    from drive.agent import ReplayBuffer, build_agent
    from drive.env import BatchDashCamEnv, EnvConfig, default_dataset, default_observer
    from drive.seeding import seed_everything
    from drive.training.rollout import start

    means = []
    for weight in (1.0, 3.0):
        seed_everything(0)
        env_cfg = EnvConfig(anticipation_weight=weight, fixation_weight=0.0)
        env = BatchDashCamEnv(default_dataset(), default_observer(env_cfg), env_cfg, batch_size=2)
        agent = build_agent(AgentConfig(), env.state_dim, -np.ones(3), np.ones(3))
        buffer = ReplayBuffer(100, env.state_dim, 3, 64)
        cfg = TrainConfig(agent=AgentConfig(batch_size=8))
        rollout = start(env, agent, seed=0)
        _, _, mean = rl.sac_steps(cfg, env, agent, buffer, rollout, 0, 6, warmup=100, progress=False)
        assert mean == pytest.approx(float(buffer.state_dict()["data"]["reward"].mean()))  # what was stored
        means.append(mean)
    assert means[1] == pytest.approx(3 * means[0], rel=1e-6) and means[0] != 0


def test_temporary_files_carry_the_process_id(tmp_path):
    from drive.fileio import partial_path

    assert str(os.getpid()) in partial_path(tmp_path / "results.json").name
    assert partial_path(tmp_path / "x.npz").suffix == ".npz"


def test_the_oracle_asked_for_without_risk_files_fails_before_playing(tiny_root, tmp_path, capsys):
    from drive.cli.evaluate import main as eval_main
    from drive.runs.preflight import risk_problems

    root = tmp_path / "data"
    shutil.copytree(tiny_root, root)
    data = DataConfig(root=str(root), frame_interval=3, synthetic_preset=None)
    assert risk_problems(data, "testing") == []
    for path in (root / "testing" / "risk").rglob("*_risk.txt"):
        path.unlink()
        break
    assert "the oracle baseline needs each clip's risk/ file" in risk_problems(data, "testing")[0]
    dump = tmp_path / "dump.npz"
    np.savez(dump, scores=np.array([[0.1, 0.9], [0.2, 0.1]]), lengths=np.array([2, 2]), labels=np.array([1, 0]),
             toas=np.array([1, -1]), fps=np.array([5.0, 5.0]), video_ids=np.array(["a", "b"]))
    assert eval_main([str(dump), "--baselines", "oracle", "random", "--out", str(tmp_path / "eval")]) == 2
    assert "oracle needs the dump's risk" in capsys.readouterr().err


def test_reinforce_plays_clips_of_different_lengths_to_their_own_ends(monkeypatch):
    """The epoch steps each slot to its own end (the longer clip and its accident are kept), masked after."""
    from drive.agent import build_agent
    from drive.data.synthetic import SceneConfig, generate_clip
    from drive.env import BatchDashCamEnv, default_observer
    from drive.seeding import derive_rng

    scene = SceneConfig(size=(48, 112), observers=2)
    clips = [generate_clip(scene, derive_rng(0, "ragged", n), n, 10.0, 1, n - 2, video_id=f"c{n}") for n in (4, 9)]
    env = BatchDashCamEnv(clips, default_observer(), batch_size=2, autoreset=False)
    cfg = TrainConfig(agent=AgentConfig(variant="reinforce"), train=LoopConfig(env_batch=2))
    agent = build_agent(cfg.agent, env.state_dim, -np.ones(3), np.ones(3))
    seen = {}
    update = agent.update

    def record(episode):
        seen.update(episode)
        return update(episode)

    monkeypatch.setattr(agent, "update", record)
    assert np.isfinite(rl._reinforce_epoch(cfg, env, agent, clips, None))
    assert seen["reward"].shape == (9, 2) and sorted(seen["mask"].sum(axis=0).tolist()) == [4, 9]
    assert env_learner.clip_lengths(clips) == [4, 9]


def test_a_mistyped_transform_is_named_as_unknown_even_without_a_size():
    from drive.data.transforms import make_transform

    with pytest.raises(ValueError, match="unknown transform 'letterbx'"):
        make_transform("letterbx", None)


def test_an_event_oracle_asked_for_on_a_dump_without_events_is_an_error(tmp_path, capsys):
    from drive.cli.evaluate import main as eval_main

    dump = tmp_path / "dump.npz"
    np.savez(dump, scores=np.array([[0.1, 0.9], [0.2, 0.1]]), lengths=np.array([2, 2]), labels=np.array([1, 0]),
             toas=np.array([1, -1]), fps=np.array([5.0, 5.0]), video_ids=np.array(["a", "b"]))
    assert eval_main([str(dump), "--baselines", "onset_oracle", "--out", str(tmp_path / "eval")]) == 2
    assert "onset_oracle needs the dump's onsets" in capsys.readouterr().err


def test_a_learner_must_supply_every_hook_of_the_run_skeleton():
    from drive.runs.workspace import Workspace

    class Partial(Workspace):
        def preflight(self):
            pass

    with pytest.raises(TypeError, match="abstract"):
        Partial(None, "unused")
