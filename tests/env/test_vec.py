"""The batched environment as Stable-Baselines3's VecEnv plays exactly what the gymnasium wrappers play one clip at
a time, and SB3's own checker passes on the wrapped environments."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")  # the baselines extra; scripts/setup.sh installs it

from stable_baselines3.common.env_checker import check_env as sb3_check_env  # noqa: E402

from drive.env import BatchDashCamEnv, DashCamEnv, default_dataset, default_observer  # noqa: E402
from drive.env.vec import BatchVecEnv  # noqa: E402
from drive.env.wrappers import ActionGrid, DiscreteActions, FrameStack  # noqa: E402


@pytest.mark.filterwarnings("ignore::UserWarning")  # SB3's advice (e.g. on unbounded boxes), not failures
def test_sb3_checker_passes_on_the_env_and_its_wrappers():
    for env in (DashCamEnv(), DiscreteActions(DashCamEnv()), FrameStack(DashCamEnv(), k=3)):
        sb3_check_env(env, warn=True, skip_render_check=True)


def test_vec_env_plays_what_frame_stack_plays_through_a_clip_end():
    clips, observer = default_dataset()[:1], default_observer()
    single = FrameStack(DashCamEnv(clips, observer), k=3)
    vec = BatchVecEnv(BatchDashCamEnv(clips, observer, batch_size=1, autoreset=True), frame_stack=3)
    expected, _ = single.reset(seed=0)
    got = vec.reset()
    assert got.shape == (1, 3 * observer.state_dim) and np.array_equal(got[0], expected)
    rng = np.random.default_rng(0)
    length, ends = clips[0].frames.shape[0], 0
    for _ in range(length + 3):  # through the clip's end and into its next play
        action = rng.uniform(-1, 1, 3).astype(np.float32)
        expected, reward, _, truncated, _ = single.step(action)
        got, rewards, dones, infos = vec.step(action[None])
        assert rewards[0] == pytest.approx(reward, abs=1e-6) and bool(dones[0]) == truncated
        if truncated:
            ends += 1
            assert np.array_equal(infos[0]["terminal_observation"], expected)
            assert infos[0]["TimeLimit.truncated"] is True
            expected, _ = single.reset()
            assert not expected[:2 * observer.state_dim].any()  # a new clip: zeros before its first state
        assert np.array_equal(got[0], expected)
    assert ends == 1 and len(vec.rewards) == length + 3


def test_vec_env_with_an_action_grid_steps_the_grids_actions():
    clips, observer = default_dataset(), default_observer()
    grid = ActionGrid(5, (3, 3))
    vec = BatchVecEnv(BatchDashCamEnv(clips, observer, batch_size=2, autoreset=True), grid=grid)
    plain = BatchDashCamEnv(clips, observer, batch_size=2, autoreset=True)
    vec.seed(7)
    assert np.array_equal(vec.reset(), plain.reset(seed=7)[0])
    assert vec.action_space.n == 45 and vec.num_envs == 2
    for indices in ([0, 44], [4, 22], [13, 40]):
        got, rewards, _, _ = vec.step(np.array(indices))
        obs, reward, _, _, info = plain.step(grid.actions(indices))
        assert np.array_equal(got, obs) and np.array_equal(rewards, reward)
    assert info["score"].tolist() == pytest.approx([0.25, 1.0])  # levels 1 and 4 of 0, .25, .5, .75, 1


def test_vec_env_refuses_an_env_that_does_not_reset_its_slots():
    env = BatchDashCamEnv(default_dataset(), default_observer(), batch_size=2, autoreset=False)
    with pytest.raises(ValueError, match="autoreset=True"):
        BatchVecEnv(env)
