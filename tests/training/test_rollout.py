"""Transitions collected from the batched env: the stored recurrent state is the one seen before acting, the
flags of a clip's last transition (agent.clip_end), the collection each agent config asks for (agent.collect)
and the paper's fixation supervision reaching the stored mask."""

import numpy as np
import pytest
import torch

from drive.agent import AgentConfig, ReplayBuffer, SACAgent
from drive.env import BatchDashCamEnv, EnvConfig, default_dataset, default_observer
from drive.seeding import seed_everything
from drive.training.rollout import collect_step, start, stored_flags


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
    terminated = data["terminated"].view(length + 2, 2)
    assert terminated[length - 1].all() and not terminated[:length - 1].any()  # clip_end: terminal (default)
    assert not data["truncated"].any()
    labels = data["label"].view(length + 2, 2)
    assert set(labels.flatten().tolist()) <= {0, 1}
    # what sequence replay reads: each slot's episode id (a new one per clip), the step, and s_{t+1}'s time
    episode, step = data["episode"].view(length + 2, 2), data["step"].view(length + 2, 2)
    assert episode[:length].tolist() == [[0, 1]] * length and episode[length].tolist() == [2, 3]
    assert step[:, 0].tolist() == list(range(length)) + [0, 1]
    fps = float(dataset[0].fps)
    next_time = data["next_time"].view(length + 2, 2)
    torch.testing.assert_close(next_time[: length - 1], data["time"].view(length + 2, 2)[: length - 1] + 1 / fps)
    assert next_time[length - 1].tolist() == data["time"].view(length + 2, 2)[length - 1].tolist()  # clip end
    assert data["prev"].view(length + 2, 2)[1].tolist() == [0, 1] and data["prev"][length * 2] == -1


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


def play(agent_config: AgentConfig, env_config: EnvConfig | None = None, steps: int | None = None, seed: int = 0):
    """Collect ``steps`` batched steps (default: one clip) with two slots; the buffer's rows and the step infos."""
    seed_everything(seed)
    dataset = default_dataset()
    env = BatchDashCamEnv(dataset, default_observer(), env_config or EnvConfig(), batch_size=2, shuffle=False)
    agent = SACAgent(env.state_dim, -np.ones(3), np.ones(3), agent_config)
    buffer = ReplayBuffer(200, env.state_dim, 3, hidden_dim=64)
    rollout = start(env, agent, seed=0)
    steps = steps or dataset[0].num_frames
    infos, observations = [], []
    for _ in range(steps):
        observations.append(rollout.obs)
        rollout, info = collect_step(env, agent, buffer, rollout)
        infos.append(info)
    data = {k: v.view(steps, 2, *v.shape[1:]) for k, v in buffer.state_dict()["data"].items()}
    return agent, data, infos, observations


@pytest.mark.parametrize("clip_end, terminated, truncated", [
    ("terminal", True, False), ("no_bootstrap_last", True, True), ("bootstrap", False, True),
])
def test_stored_flags_at_the_clip_end(clip_end, terminated, truncated):
    _, data, infos, _ = play(AgentConfig(clip_end=clip_end))
    last = len(infos) - 1
    assert infos[last]["_final_obs"].all()  # both clips end at the last step
    assert data["terminated"][last].tolist() == [terminated, terminated]
    assert data["truncated"][last].tolist() == [truncated, truncated]
    assert not data["terminated"][:last].any() and not data["truncated"][:last].any()  # the other steps: neither
    torch.testing.assert_close(data["next_obs"][last], torch.as_tensor(infos[last]["final_obs"]))  # its own state


def test_stored_flags_keep_a_real_termination_and_refuse_an_unknown_choice():
    terminated, truncated = np.array([True, False, False]), np.array([False, True, False])
    for clip_end in ("terminal", "no_bootstrap_last", "bootstrap"):
        assert stored_flags(terminated, truncated, clip_end)[0][0]  # an MDP end stays one
    assert stored_flags(terminated, truncated, "terminal")[0].tolist() == [True, True, False]
    with pytest.raises(ValueError, match="clip_end"):
        stored_flags(terminated, truncated, "cut")


@pytest.mark.parametrize("clip_end, bootstraps", [("terminal", False), ("no_bootstrap_last", False),
                                                  ("bootstrap", True)])
def test_clip_end_decides_whether_the_last_transition_bootstraps(clip_end, bootstraps):
    from drive.agent import losses

    _, data, _, _ = play(AgentConfig(clip_end=clip_end))
    reward, terminated = data["reward"].flatten(), data["terminated"].flatten()
    q = torch.ones(len(reward), 1)  # Q' = 1 everywhere: the target is r + gamma where it bootstraps, r where not
    target = losses.td_target(reward[:, None], terminated[:, None], q, q, torch.zeros_like(q), 0.0, 0.99)[:, 0]
    bootstrap = (target - reward).view(-1, 2)
    torch.testing.assert_close(bootstrap[:-1], torch.full_like(bootstrap[:-1], 0.99))  # every other step does
    torch.testing.assert_close(bootstrap[-1], torch.full((2,), 0.99 if bootstraps else 0.0))


@pytest.mark.parametrize("overrides, mode", [
    ({}, "stochastic"), ({"variant": "sl"}, "deterministic"), ({"variant": "sl_mlp"}, "deterministic"),
    ({"actor_rl_gradient": False}, "noisy"),
])
def test_collection_follows_the_agent_config(overrides, mode):
    agent, data, infos, observations = play(AgentConfig(**overrides), steps=6)
    assert {info["collect"] for info in infos} == {mode}
    hidden = agent.initial_hidden(2)
    gaps = []
    for k in range(6):  # replay the deterministic policy over the stored states
        greedy, hidden = agent.act(observations[k], hidden, deterministic=True)
        gaps.append(np.abs(data["action"][k].numpy() - greedy))
    gaps = np.array(gaps)
    if mode == "deterministic":
        assert gaps.max() < 1e-6  # the action evaluation takes
    elif mode == "noisy":
        assert 1e-4 < gaps.mean() < 0.2 and np.abs(data["action"].numpy()).max() <= 1  # small noise, in the box
    else:
        assert gaps.mean() > 0.2  # sampled from the untrained spread: far from tanh(mean)


def test_an_explicit_deterministic_argument_overrides_the_config():
    seed_everything(0)
    env = BatchDashCamEnv(default_dataset(), default_observer(), EnvConfig(), batch_size=2)
    agent = SACAgent(env.state_dim, -np.ones(3), np.ones(3), AgentConfig(variant="sl"))
    buffer = ReplayBuffer(20, env.state_dim, 3, hidden_dim=64)
    rollout = start(env, agent, seed=0)
    assert collect_step(env, agent, buffer, rollout, deterministic=False)[1]["collect"] == "stochastic"
    assert collect_step(env, agent, buffer, rollout, random_actions=True)[1]["collect"] == "random"


def test_the_paper_fixation_supervision_reaches_the_stored_mask():
    k = default_dataset()[0].toa  # slot 0 plays the first clip (a positive), slot 1 the second (a negative)
    _, dense, _, _ = play(AgentConfig())
    _, paper, _, _ = play(AgentConfig(), EnvConfig(fixation_supervision="paper"))
    assert not paper["gt_fixation_mask"][:k + 1].any() and not paper["gt_fixation_mask"][:, 1].any()
    assert torch.equal(paper["gt_fixation_mask"][k + 1:, 0], dense["gt_fixation_mask"][k + 1:, 0])
    assert dense["gt_fixation_mask"][:k + 1].sum() > 10  # what "dense" would have supervised
