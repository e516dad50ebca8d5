"""scripts/diagnose_run.py: its return and R² helpers by hand, its four sections on a real tiny drive-train run,
the staleness measure at zero for a buffer the agent itself just filled, and a clear refusal of a missing run."""

import json
import math

import numpy as np
import pytest
import torch
from torch.utils.data import Subset

from drive.agent import AgentConfig, ReplayBuffer
from drive.data import DataConfig
from drive.env import BatchDashCamEnv, make_observer
from drive.pretraining.saliency import SaliencyModelConfig, saliency_model
from drive.seeding import seed_everything
from drive.training.env_learner import LoopConfig, TrainConfig, clip_lengths
from drive.training.registry import train
from drive.training.rollout import collect_step, start

from ..evaluation.test_results_table import script as load_script


def script():
    return load_script("diagnose_run")


@pytest.fixture(scope="module")
def tiny_run(tiny_root, tiny_saliency, tmp_path_factory):
    """A finished one-epoch SAC run (recurrent, replay buffer kept) on two training clips."""
    run = tmp_path_factory.mktemp("diagnosed")
    cfg = TrainConfig(data=DataConfig(root=str(tiny_root), frame_interval=3, synthetic_preset=None),
                      saliency=SaliencyModelConfig(checkpoint=str(tiny_saliency)),
                      agent=AgentConfig(batch_size=8, updates_per_step=1, replay_size=1000),
                      train=LoopConfig(epochs=1, env_batch=2, start_steps=8, eval_batch=4, max_train_clips=2))
    train(cfg, run)
    return run


def test_returns_and_r_squared_by_hand():
    module = script()
    np.testing.assert_allclose(module.discounted_returns([1.0, 0.0, 2.0], 0.5), [1.5, 1.0, 2.0])
    assert module.r_squared([1.0, 2.0, 3.0], [1.0, 2.0, 3.0]) == 1.0
    assert module.r_squared([2.0, 2.0, 2.0], [1.0, 2.0, 3.0]) == 0.0  # the targets' mean
    assert module.r_squared([3.0, 2.0, 1.0], [1.0, 2.0, 3.0]) == pytest.approx(-3.0)  # SS_res 8, SS_tot 2
    assert module.r_squared([1.0, 2.0], [5.0, 5.0]) is None


def test_the_four_sections_of_a_tiny_run(tiny_run, tmp_path, capsys):
    out = tmp_path / "diagnosis.json"
    assert script().main([str(tiny_run), "--clips", "4", "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert {"critic", "gradients", "memory", "ramp"} <= set(result) and result["skipped"] == {}
    critic = result["critic"]
    assert isinstance(critic["r2"], float) and math.isfinite(critic["r2"]) and critic["r2"] <= 1
    assert set(critic["per_class"]) == {"negatives", "positives"}
    assert critic["per_class"]["negatives"]["reward_alarm_gap"] == pytest.approx(-0.25)  # the constant weight
    grads = result["gradients"]
    assert -1 <= grads["cosine"] <= 1 and grads["actor_norm"] > 0 and grads["accident_norm"] > 0
    memory = result["memory"]
    assert math.isfinite(memory["relative_l2"]["median"]) and memory["relative_l2"]["median"] >= 0
    assert memory["rows"] > 0 and memory["checkpoint"] == "agent_epoch_001.pt"
    dump = np.load(tiny_run / "test_scores.npz")
    negatives = dump["lengths"][dump["labels"] == 0]
    assert len(result["ramp"]["negatives_curve"]) == negatives.max()
    assert 0 <= result["ramp"]["auc_clock"] <= 1
    assert "critic: R2 of Q against the return" in capsys.readouterr().out


def test_the_gradients_leave_the_agent_as_it_was_and_fresh_memory_is_not_stale(tiny_run):
    module = script()
    seed_everything(0)
    cfg, payload = module.load_run(tiny_run)
    agent = module.restored_agent(cfg.agent, payload["state_dim"], payload)
    observer = make_observer(saliency_model(cfg, tiny_run, "cpu"), cfg.env, "cpu")
    dataset = module.open_split(cfg.data, cfg.data.val_split, maps=False)
    before = {k: v.clone() for k, v in agent.state_dict().items()}
    module.gradient_section(agent, module.collect(agent, Subset(dataset, [0, 1]), observer, cfg.env))
    assert all(torch.equal(v, before[k]) for k, v in agent.state_dict().items())
    assert all(p.grad is None for p in agent.parameters())
    env = BatchDashCamEnv(dataset, observer, cfg.env, batch_size=2)
    buffer = ReplayBuffer(500, env.state_dim, 3, cfg.agent.hidden_size, generator=torch.Generator().manual_seed(0))
    rollout = start(env, agent, seed=0)
    for _ in range(25):
        rollout, _ = collect_step(env, agent, buffer, rollout)
    numbers = module.staleness(agent, buffer, 32, max(clip_lengths(dataset)))
    assert numbers["rows"] > 0 and numbers["relative_l2"]["mean"] < 1e-5 and numbers["score_change"] < 1e-6
    with torch.no_grad():  # other weights than those that filled it: the stored states are stale
        agent.heads[0].cell.weight_hh.mul_(1.5)
    assert module.staleness(agent, buffer, 32, max(clip_lengths(dataset)))["relative_l2"]["mean"] > 1e-3


def test_a_missing_run_folder_is_refused_by_name(tmp_path):
    absent = tmp_path / "no_such_run"
    with pytest.raises(SystemExit) as refused:
        script().main([str(absent)])
    assert str(absent) in str(refused.value) and "config.json" in str(refused.value)
