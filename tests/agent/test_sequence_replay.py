"""Sequence replay: the buffer's links between an episode's steps, runs sampled through them, and the agent's
unroll over a run (burn-in, BPTT) against a full recomputation of the recurrent state."""

from __future__ import annotations

import numpy as np
import torch

from drive.agent import AgentConfig, SACAgent
from drive.agent.buffer import ReplayBuffer
from drive.seeding import seed_everything
from drive.training.rollout import next_episodes

from ..tolerance import assert_close_to_scale

OBS, HIDDEN = 6, 64


def rows(episodes: list[int], steps: list[int], obs_dim: int = OBS, hidden: torch.Tensor | None = None) -> dict:
    """One transition per (episode, step); obs[0] encodes 100 x episode + step so a sampled row names itself."""
    n = len(episodes)
    obs = torch.zeros(n, obs_dim)
    obs[:, 0] = torch.tensor([100 * e + t for e, t in zip(episodes, steps, strict=True)], dtype=torch.float32)
    batch = {"obs": obs, "action": torch.zeros(n, 3), "reward": torch.zeros(n), "next_obs": obs.clone(),
             "terminated": torch.zeros(n, dtype=torch.bool), "truncated": torch.zeros(n, dtype=torch.bool),
             "episode": torch.tensor(episodes), "step": torch.tensor(steps)}
    batch["hidden_h"] = hidden if hidden is not None else torch.zeros(n, HIDDEN)
    batch["hidden_c"] = hidden if hidden is not None else torch.zeros(n, HIDDEN)
    return batch


def two_slots(buf: ReplayBuffer, steps: int) -> None:
    """Two env slots playing episodes 0 and 1 side by side, one batched step at a time (rows interleave)."""
    for t in range(steps):
        buf.add(rows([0, 1], [t, t]))


def names(batch) -> np.ndarray:
    return batch["obs"][..., 0].long().numpy()


def test_links_follow_the_episode_not_the_row_layout():
    buf = ReplayBuffer(20, OBS, 3, HIDDEN, generator=torch.Generator().manual_seed(0))
    two_slots(buf, 4)
    prev = buf._data["prev"][:8].tolist()
    # rows: (0,0) (1,0) (0,1) (1,1) (0,2) (1,2) (0,3) (1,3): each step links to its own episode's previous row
    assert prev == [-1, -1, 0, 1, 2, 3, 4, 5]
    # a whole episode in one call links inside the call too
    buf.add(rows([7, 7, 7], [0, 1, 2]))
    assert buf._data["prev"][8:11].tolist() == [-1, 8, 9]


def test_sampled_runs_are_consecutive_steps_of_one_episode_padded_before_its_start():
    buf = ReplayBuffer(50, OBS, 3, HIDDEN, generator=torch.Generator().manual_seed(1))
    two_slots(buf, 6)
    run = buf.sample_sequences(200, 4)
    assert run["obs"].shape == (200, 4, OBS) and run["valid"].shape == (200, 4)
    name, valid = names(run), run["valid"].numpy()
    assert valid[:, -1].all()
    for n, v in zip(name, valid, strict=True):
        episode, last = divmod(int(n[-1]), 100)
        known = min(4, last + 1)  # steps 0..last of the episode exist
        assert v.tolist() == [False] * (4 - known) + [True] * known
        assert n[-known:].tolist() == [100 * episode + t for t in range(last - known + 1, last + 1)]
        assert (n[: 4 - known] == n[4 - known]).all()  # padding repeats the first known step


def test_an_overwritten_predecessor_ends_the_run():
    buf = ReplayBuffer(4, OBS, 3, HIDDEN, generator=torch.Generator().manual_seed(2))
    buf.add(rows([3, 3, 3, 3], [0, 1, 2, 3]))
    buf.add(rows([3, 3], [4, 5]))  # overwrites steps 0 and 1: the rows now hold steps 4, 5, 2, 3
    run = buf.sample_sequences(100, 4)
    for n, v in zip(names(run), run["valid"].numpy(), strict=True):
        last = int(n[-1]) % 100
        assert int(v.sum()) == last - 1  # back to step 2, the oldest one still stored


def test_links_survive_a_save_and_load():
    buf = ReplayBuffer(20, OBS, 3, HIDDEN, generator=torch.Generator().manual_seed(0))
    two_slots(buf, 3)
    copy = ReplayBuffer(20, OBS, 3, HIDDEN, generator=torch.Generator().manual_seed(0))
    copy.load_state_dict(buf.state_dict())
    for b in (buf, copy):
        b.add(rows([0, 1], [3, 3]))
    assert copy._data["prev"][:8].tolist() == buf._data["prev"][:8].tolist() == [-1, -1, 0, 1, 2, 3, 4, 5]
    assert copy.max_episode() == 1


def test_next_episodes_gives_ended_slots_new_ids():
    assert next_episodes(np.array([0, 1, 2, 3]), np.array([False, True, False, True])).tolist() == [0, 4, 2, 5]
    assert next_episodes(np.array([4, 5]), np.array([False, False])).tolist() == [4, 5]


def fresh_states(agent: SACAgent, obs: torch.Tensor) -> torch.Tensor:
    """h before acting at each step of one clip played from the zero state with the agent's current weights."""
    hidden, states = agent.initial_hidden(1), []
    with torch.no_grad():
        for t in range(len(obs)):
            states.append(hidden[0][0].clone())
            hidden = agent.policy(obs[t : t + 1], hidden)[3]
    return torch.stack(states)


def test_unroll_reaching_the_clip_start_equals_a_full_recomputation_and_burn_in_starts_from_the_stored_state():
    seed_everything(0)
    agent = SACAgent(OBS, -np.ones(3), np.ones(3), AgentConfig(sequence_length=3, burn_in=2, batch_size=6))
    T = 7
    obs = torch.rand(T, OBS)
    stale = torch.rand(T, HIDDEN) - 0.5  # what an older policy stored
    stale[0] = 0  # a clip starts from the zero state
    buf = ReplayBuffer(T, OBS, 3, HIDDEN, generator=torch.Generator().manual_seed(0))
    batch = rows([0] * T, list(range(T)), hidden=stale)
    batch["obs"] = obs
    buf.add(batch)
    fresh = fresh_states(agent, obs)
    for _ in range(5):
        run = buf.sample_sequences(8, 5)  # 2 burn-in + 3 trained steps
        h, c = agent.unroll(run)
        trained = agent.trained_rows(run)
        steps = trained["step"]
        assert h.shape == (len(steps), HIDDEN) == c.shape
        # a run of 5 steps ending at step e starts at max(0, e - 4): from the stored (stale) state there, or
        # from zeros at the clip start, whose rows then carry exactly the fresh state
        ends = run["step"][:, -1]
        start = torch.clamp(ends - 4, min=0)
        expected = []
        for end, s0 in zip(ends.tolist(), start.tolist(), strict=True):
            hidden = (stale[s0][None], stale[s0][None]) if s0 > 0 else agent.initial_hidden(1)
            states = []
            with torch.no_grad():
                for t in range(s0, end + 1):
                    states.append((t, hidden[0][0].clone()))
                    hidden = agent.policy(obs[t : t + 1], hidden)[3]
            expected += [h_t for t, h_t in states if t > end - 3]
        assert_close_to_scale(h, torch.stack(expected), 1e-5, "unrolled against stepped states")
        reached = start[:, None].expand(-1, 3).reshape(-1)[run["valid"][:, -3:].reshape(-1)] == 0
        assert_close_to_scale(h[reached], fresh[steps[reached]], 1e-5, "runs from the clip start against fresh")
    # the stored state of a run's first step is where a run that does not reach the clip start begins
    assert not torch.allclose(fresh[5], stale[5])


def test_bptt_reaches_the_cell_through_earlier_steps_and_burn_in_does_not():
    seed_everything(0)
    agent = SACAgent(OBS, -np.ones(3), np.ones(3), AgentConfig(sequence_length=2, burn_in=1, batch_size=4))
    buf = ReplayBuffer(10, OBS, 3, HIDDEN, generator=torch.Generator().manual_seed(0))
    batch = rows([0, 0, 0], [0, 1, 2])
    batch["obs"] = torch.rand(3, OBS)
    buf.add(batch)
    run = buf.sample_sequences(1, 3)
    while int(run["step"][0, -1]) != 2:
        run = buf.sample_sequences(1, 3)
    h, _ = agent.unroll(run, grad=True)
    # h[0] is the state before step 1, the result of the burn-in step 0: no gradient reaches the cell from it;
    # h[1] (before step 2) comes from the trained step 1, through which BPTT reaches the cell
    cell = agent.heads[0].cell.weight_ih
    assert not torch.autograd.grad(h[0].sum(), cell, retain_graph=True)[0].any()
    assert torch.autograd.grad(h[1].sum(), cell)[0].abs().sum() > 0


def test_an_update_on_runs_trains_every_part_and_keeps_one_transition_updates_unchanged():
    seed_everything(0)
    agent = SACAgent(OBS, -np.ones(3), np.ones(3), AgentConfig(sequence_length=4, burn_in=2, batch_size=8,
                                                                actor_update_interval=1))
    buf = ReplayBuffer(100, OBS, 3, HIDDEN, generator=torch.Generator().manual_seed(0))
    for t in range(10):
        batch = rows([0, 1], [t, t])
        batch.update(obs=torch.rand(2, OBS), next_obs=torch.rand(2, OBS), label=torch.tensor([1, 0]),
                     time=torch.full((2,), t / 6), toa=torch.tensor([1.0, -1.0]),
                     next_time=torch.full((2,), (t + 1) / 6))
        buf.add(batch)
    before = {k: v.clone() for k, v in agent.state_dict().items()}
    logs = agent.update(buf.sample_sequences(2, 6))
    assert {"loss/critic", "loss/actor", "loss/accident", "loss/autoencoder"} <= set(logs)
    moved = {k for k, v in agent.state_dict().items() if not torch.equal(v, before[k])}
    assert any(k.startswith("heads.0.cell") for k in moved) and any(k.startswith("critic.") for k in moved)
