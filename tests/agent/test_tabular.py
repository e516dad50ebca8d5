"""Tabular Q-learning and SARSA: the update rules by hand on a two-state chain, epsilon's schedule, checkpoints."""

import numpy as np
import pytest

from drive.agent.tabular import TabularAgent, TabularConfig


def chain_agent(rule: str) -> TabularAgent:
    agent = TabularAgent(2, 2, TabularConfig(lr=0.5, gamma=0.9), rule)
    agent.q[:] = [[0.0, 1.0], [2.0, 4.0]]
    return agent


def test_q_learning_bootstraps_from_the_best_next_action():
    agent = chain_agent("q_learning")
    # s=0, a=0, r=1 -> s'=1; max Q(1, .) = 4: target 1 + 0.9 * 4 = 4.6; Q(0, 0) = 0 + 0.5 * 4.6 = 2.3
    error = agent.update([0], [0], [1.0], [1], [0], [False])
    assert agent.q[0, 0] == pytest.approx(2.3) and error == pytest.approx(4.6)
    # a terminal transition does not bootstrap: Q(1, 1) = 4 + 0.5 * (0 - 4) = 2
    agent.update([1], [1], [0.0], [0], [0], [True])
    assert agent.q[1, 1] == pytest.approx(2.0)


def test_sarsa_bootstraps_from_the_action_taken_next():
    agent = chain_agent("sarsa")
    # a' = 0 in s' = 1: Q(1, 0) = 2, target 1 + 0.9 * 2 = 2.8; Q(0, 0) = 1.4
    agent.update([0], [0], [1.0], [1], [0], [False])
    assert agent.q[0, 0] == pytest.approx(1.4)


def test_repeated_pairs_in_one_batch_compound_as_one_at_a_time():
    batch, single = chain_agent("q_learning"), chain_agent("q_learning")
    batch.update([0, 0], [1, 1], [1.0, 1.0], [1, 1], [0, 0], [False, False])
    for _ in range(2):
        single.update([0], [1], [1.0], [1], [0], [False])
    assert np.array_equal(batch.q, single.q) and batch.updates == 2


def test_epsilon_decays_linearly_and_greedy_ties_take_the_lowest_index():
    agent = TabularAgent(3, 4, TabularConfig(epsilon_start=1.0, epsilon_end=0.1, epsilon_decay_steps=100))
    assert agent.epsilon() == 1.0
    agent.transitions = 50
    assert agent.epsilon() == pytest.approx(0.55)
    agent.transitions = 1000
    assert agent.epsilon() == pytest.approx(0.1)
    assert agent.act(np.array([0, 1]), np.random.default_rng(0), explore=False).tolist() == [0, 0]
    agent.q[1, 2] = 1.0
    assert agent.act(np.array([1]), np.random.default_rng(0), explore=False).tolist() == [2]


def test_exploration_follows_epsilon():
    agent = TabularAgent(1, 10, TabularConfig(epsilon_start=0.0, epsilon_end=0.0))
    agent.q[0, 7] = 1.0
    rng = np.random.default_rng(0)
    assert set(agent.act(np.zeros(200, int), rng).tolist()) == {7}  # epsilon 0: always greedy
    agent.config = TabularConfig(epsilon_start=1.0, epsilon_end=1.0)
    assert len(set(agent.act(np.zeros(200, int), rng).tolist())) == 10  # epsilon 1: uniform


def test_checkpoint_round_trip_and_bad_configs():
    agent = chain_agent("sarsa")
    agent.update([0], [0], [1.0], [1], [0], [False])
    again = TabularAgent(2, 2, TabularConfig(), "sarsa")
    again.restore(agent.checkpoint())
    assert np.array_equal(again.q, agent.q) and again.updates == 1
    with pytest.raises(ValueError, match="Q table is"):
        TabularAgent(3, 2).restore(agent.checkpoint())
    with pytest.raises(ValueError, match="rule must be one of"):
        TabularAgent(2, 2, rule="td")
    with pytest.raises(ValueError, match="must be >= 1"):
        TabularConfig(cells=0)
    with pytest.raises(ValueError, match="epsilon_end <= epsilon_start"):
        TabularConfig(epsilon_start=0.1, epsilon_end=0.5)
