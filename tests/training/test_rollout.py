"""Transitions collected from the batched env: the stored recurrent state is the one seen before acting."""

import numpy as np
import torch

from drive.agent import AgentConfig, ReplayBuffer, SACAgent
from drive.env import BatchDashCamEnv, EnvConfig, default_dataset, default_observer
from drive.seeding import seed_everything
from drive.training.rollout import collect_step, start


def test_stored_hidden_is_the_one_before_acting_and_resets_with_the_clip():
    seed_everything(0)
    dataset = default_dataset()
    env = BatchDashCamEnv(dataset, default_observer(), EnvConfig(), batch_size=2)
    agent = SACAgent(env.state_dim, -np.ones(3), np.ones(3), AgentConfig())
    buffer = ReplayBuffer(200, env.state_dim, 3, hidden_dim=64)
    rollout = start(env, agent, seed=0)
    length = dataset[0].num_frames
    seen = []
    for _ in range(length + 2):
        seen.append(rollout.hidden[0].clone())
        rollout, info = collect_step(env, agent, buffer, rollout)
    data = buffer.state_dict()["data"]  # the filled rows, in insertion order (no wrap-around here)
    stored = data["hidden_h"].view(length + 2, 2, 64)
    for k in range(length + 2):
        torch.testing.assert_close(stored[k], seen[k])
    assert stored[0].abs().sum() == 0 and stored[1].abs().sum() > 0  # zeros at a clip's start, then carried
    assert stored[length].abs().sum() == 0  # the next clip starts from zeros again
    truncated = data["truncated"].view(length + 2, 2)
    assert truncated[length - 1].all() and not truncated[:length - 1].any()
    assert not data["terminated"].any()  # a clip's end is not an accident
    labels = data["label"].view(length + 2, 2)
    assert set(labels.flatten().tolist()) <= {0, 1}


def test_agent_learns_from_collected_transitions():
    seed_everything(1)
    env = BatchDashCamEnv(default_dataset(), default_observer(), EnvConfig(), batch_size=2)
    agent = SACAgent(env.state_dim, -np.ones(3), np.ones(3), AgentConfig(actor_update_interval=1))
    buffer = ReplayBuffer(500, env.state_dim, 3, hidden_dim=64)
    rollout = start(env, agent, seed=0)
    for _ in range(30):
        rollout, _ = collect_step(env, agent, buffer, rollout)
    first = agent.update(buffer.sample(64))
    for _ in range(80):
        last = agent.update(buffer.sample(64))
    assert last["loss/accident"] < first["loss/accident"] and last["loss/critic"] < first["loss/critic"]
