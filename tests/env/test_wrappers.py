"""The discrete action grid, the state codebook, frame stacking, and the gymnasium wrappers under check_env."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from drive.env import DashCamEnv
from drive.env.wrappers import ActionGrid, DiscreteActions, DiscreteStates, FrameStack, StateCodebook, stack_states


def test_action_grid_holds_the_corners_the_centre_and_the_score_levels_exactly():
    grid = ActionGrid(5, (3, 3))
    assert grid.n == 45
    assert grid.actions([0]).tolist() == [[-1.0, -1.0, -1.0]]  # score 0, left, bottom
    assert grid.actions([4]).tolist() == [[-1.0, 0.0, 0.0]]  # score 0, the centre
    assert grid.actions([44]).tolist() == [[1.0, 1.0, 1.0]]  # score 1, right, top
    assert grid.actions([2]).tolist() == [[-1.0, 1.0, -1.0]]  # x runs fastest
    assert sorted({float(s) for s in grid.table[:, 0]}) == [-1.0, -0.5, 0.0, 0.5, 1.0]  # scores 0, .25, ... 1
    assert grid.nearest(grid.table).tolist() == list(range(45))
    assert grid.nearest([[0.1, 0.05, -0.02]]).tolist() == [22]  # score 0.55 -> 0.5, centre
    with pytest.raises(ValueError, match="action indices must lie in"):
        grid.actions([45])
    with pytest.raises(ValueError, match=">= 2 score levels"):
        ActionGrid(1)


def test_codebook_assigns_each_state_to_its_nearest_centre():
    rng = np.random.default_rng(0)
    centres = np.array([[0.0, 0.0], [5.0, 5.0], [-5.0, 5.0]], np.float32)
    states = np.concatenate([c + 0.1 * rng.standard_normal((50, 2)) for c in centres]).astype(np.float32)
    book = StateCodebook.fit(states, 3, seed=0)
    cells = book.assign(states)
    assert len(set(cells[:50])) == len(set(cells[50:100])) == len(set(cells[100:])) == 1
    assert len(set(cells.tolist())) == 3
    again = StateCodebook.from_state_dict(book.state_dict())
    assert np.array_equal(again.assign(states), cells)
    brute = ((states[:, None] - book.centres[None]) ** 2).sum(axis=2).argmin(axis=1)
    assert np.array_equal(cells, brute)
    with pytest.raises(ValueError, match="need at least 4 distinct states"):
        StateCodebook.fit(np.zeros((10, 2), np.float32), 4)


def test_stack_states_keeps_the_last_k_and_restarts_on_a_new_clip():
    h = stack_states(None, np.array([[1.0], [2.0]]), 3)
    assert h[:, :, 0].tolist() == [[0, 0, 1], [0, 0, 2]]
    h = stack_states(h, np.array([[3.0], [4.0]]), 3)
    h = stack_states(h, np.array([[5.0], [6.0]]), 3, reset=np.array([False, True]))
    assert h[:, :, 0].tolist() == [[1, 3, 5], [0, 0, 6]]


@pytest.mark.filterwarnings("ignore:.*is different from the unwrapped version")  # wrappers are what is checked
def test_wrapped_envs_pass_gymnasiums_checker():
    check_env(DiscreteActions(DashCamEnv()), skip_render_check=True)
    stacked = FrameStack(DashCamEnv(), k=3)
    check_env(stacked, skip_render_check=True)
    obs, _ = stacked.reset(seed=0)
    assert obs.shape == (3 * 128,) and not obs[:256].any() and obs[256:].any()
    base = DashCamEnv()
    states = [base.reset(seed=0)[0]]
    for _ in range(20):
        states.append(base.step(base.action_space.sample())[0])
    book = StateCodebook.fit(np.stack(states), 4, seed=0)
    discrete = DiscreteStates(DiscreteActions(DashCamEnv(), 3, (2, 2)), book)
    check_env(discrete, skip_render_check=True)
    assert isinstance(discrete.observation_space, gymnasium.spaces.Discrete) and discrete.action_space.n == 12
    cell, _ = discrete.reset(seed=0)
    assert 0 <= cell < 4
