"""The gymnasium environment and its batched form."""

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import drive.env  # noqa: F401  (registers drive/DashCam-v0)
from drive.env import BatchDashCamEnv, DashCamEnv, EnvConfig, default_dataset, make_observer
from drive.vision.attention import AttentionObserver, BottomUpCache
from drive.vision.saliency import build_saliency_model

from ..tolerance import assert_close_to_scale


def light_model(seed: int = 0):
    torch.manual_seed(seed)
    return build_saliency_model("light").eval()


def observer(cache=None, fusion="dynamic", model=None):
    return AttentionObserver(model or light_model(), fusion=fusion, cache=cache)


def actions(n: int, seed: int = 1) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, (n, 3)).astype(np.float32)


def play(env: DashCamEnv, seed: int, steps: np.ndarray):
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, info["video_id"])]
    for action in steps:
        obs, reward, terminated, truncated, info = env.step(action)
        out.append((obs, reward, info["video_id"]))
        if truncated:
            obs, info = env.reset()
    return out


def test_passes_gymnasiums_env_checker():
    env = gymnasium.make("drive/DashCam-v0")
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and obs.shape == (128,)
    assert env.action_space.shape == (3,)


def test_an_episode_is_one_clip_and_ends_truncated():
    env = DashCamEnv()
    obs, info = env.reset(seed=0, options={"clip_index": 0})
    clip = default_dataset()[0]
    assert info["video_id"] == clip.video_id and info["label"] == 1 and info["toa"] == clip.toa
    for t in range(clip.num_frames):
        obs, reward, terminated, truncated, info = env.step(np.array([1.0, 0.0, 0.0], np.float32))
        assert not terminated
        assert truncated == (t == clip.num_frames - 1)
        assert info["step"] == t and info["time"] == pytest.approx(t / clip.fps)
        assert info["score"] == 1.0 and 0 <= reward <= 2
    with pytest.raises(RuntimeError, match="episode is over"):
        env.step(np.zeros(3, np.float32))


def test_state_halves_are_unit_norm():
    env = DashCamEnv()
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(np.zeros(3, np.float32))
    half = len(obs) // 2
    assert np.linalg.norm(obs[:half]) == pytest.approx(1.0, abs=1e-5)
    assert np.linalg.norm(obs[half:]) == pytest.approx(1.0, abs=1e-5)


def test_rewards_follow_the_clip_labels():
    env = DashCamEnv(config=EnvConfig(fixation_reward=False))
    clip = default_dataset()[0]  # positive, toa 18 at 6 fps
    env.reset(seed=0, options={"clip_index": 0})
    rewards = [env.step(np.array([1.0, 0, 0], np.float32))[1] for _ in range(clip.num_frames)]
    toa_s = clip.toa / clip.fps
    expected = [np.expm1(max(0.0, toa_s - t / clip.fps)) / np.expm1(toa_s) for t in range(clip.num_frames)]
    np.testing.assert_allclose(rewards, expected, rtol=1e-5, atol=1e-7)
    env.reset(options={"clip_index": 1})  # negative: a correct "no accident" earns the constant weight
    assert env.step(np.array([-1.0, 0, 0], np.float32))[1] == pytest.approx(0.25)
    assert env.step(np.array([1.0, 0, 0], np.float32))[1] == 0.0


def test_fixation_reward_is_one_at_the_next_ground_truth_fixation():
    env = DashCamEnv(config=EnvConfig(negative_reward="reference"))
    clip = default_dataset()[1]  # a negative: the anticipation reward is 0 under "reference"
    env.reset(options={"clip_index": 1})
    assert clip.fixation_mask[1]
    height, width = clip.size
    x, y = clip.fixations[1]
    action = np.array([-1.0, x / (width / 2) - 1, 1 - y / (height / 2)], np.float32)
    _, reward, _, _, info = env.step(action)
    np.testing.assert_allclose(info["fixation"], clip.fixations[1], atol=1e-4)
    assert reward == pytest.approx(1.0, abs=1e-5)


def test_same_seed_same_episodes():
    steps = actions(40)
    first, second = play(DashCamEnv(), 3, steps), play(DashCamEnv(), 3, steps)
    for (a, ra, va), (b, rb, vb) in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
        assert ra == rb and va == vb
    other = play(DashCamEnv(), 4, steps)
    assert [v for *_, v in other] != [v for *_, v in first] or not all(
        np.array_equal(a[0], b[0]) for a, b in zip(first, other, strict=True))


def test_batched_env_equals_single_envs():
    dataset = default_dataset()
    shared = observer()
    batch = BatchDashCamEnv(dataset, shared, EnvConfig(), batch_size=3, autoreset=False)
    obs_b, _ = batch.reset(indices=[0, 1, 2])
    singles = [DashCamEnv(dataset, shared) for _ in range(3)]
    obs_s = [env.reset(options={"clip_index": i})[0] for i, env in enumerate(singles)]
    assert_close_to_scale(obs_b, np.stack(obs_s), 1e-4, "reset states")
    steps = actions(3 * 10, seed=5).reshape(10, 3, 3)
    for step in steps:
        obs_b, r_b, _, trunc_b, info_b = batch.step(step)
        results = [env.step(a) for env, a in zip(singles, step, strict=True)]
        assert_close_to_scale(obs_b, np.stack([r[0] for r in results]), 1e-4, "states")
        np.testing.assert_allclose(r_b, [r[1] for r in results], atol=1e-6)
        np.testing.assert_allclose(info_b["rho"], [r[4]["rho"] for r in results], atol=1e-7)


def test_batched_env_autoresets_with_the_final_observation_in_info():
    dataset = default_dataset()
    batch = BatchDashCamEnv(dataset, observer(), EnvConfig(), batch_size=2)
    batch.reset(seed=0)
    length = dataset[0].num_frames
    for _ in range(length - 1):
        _, _, _, truncated, info = batch.step(np.zeros((2, 3), np.float32))
        assert not truncated.any()
    last_states = np.stack([e.state.numpy() for e in batch.episodes])
    obs, _, _, truncated, info = batch.step(np.zeros((2, 3), np.float32))
    assert truncated.all() and info["_final_obs"].all()
    assert [e.t for e in batch.episodes] == [0, 0]  # new clips started
    # There is no frame after the last: the final observation is the last frame's, the returned one the new clip's.
    np.testing.assert_array_equal(info["final_obs"], last_states)
    np.testing.assert_array_equal(obs, np.stack([e.state.numpy() for e in batch.episodes]))
    assert not np.allclose(obs, last_states)


def test_cached_and_uncached_observations_are_identical(tmp_path):
    dataset = default_dataset()
    model = light_model()
    runs = []
    for cache in (None, BottomUpCache(64), BottomUpCache(64, tmp_path / "cache")):
        env = DashCamEnv(dataset, AttentionObserver(model, cache=cache))
        runs.append(play(env, 0, actions(30)))
        if cache is not None:
            again = play(env, 0, actions(30))  # second pass: served from the cache
            assert cache.hits > 0
            for a, b in zip(runs[-1], again, strict=True):
                np.testing.assert_array_equal(a[0], b[0])
    for other in runs[1:]:
        for a, b in zip(runs[0], other, strict=True):
            np.testing.assert_array_equal(a[0], b[0])
    # A new observer reading the same folder serves every clip from disk.
    disk = BottomUpCache(64, tmp_path / "cache")
    fresh = DashCamEnv(dataset, AttentionObserver(model, cache=disk))
    np.testing.assert_array_equal(play(fresh, 0, actions(30))[5][0], runs[0][5][0])
    assert disk.misses == 0 and disk.hits > 0


def test_fusion_modes_change_the_state_as_documented():
    dataset = default_dataset()
    model = light_model()
    step = np.array([0.8, 0.3, -0.2], np.float32)
    states = {}
    for fusion in ("bottom_up", "static", "dynamic"):
        env = DashCamEnv(dataset, AttentionObserver(model, fusion=fusion, rho=0.97, margin=0.5))
        env.reset(options={"clip_index": 0})
        obs, _, _, _, info = env.step(step)
        states[fusion] = obs
        expected_rho = {"bottom_up": 0.0, "static": 0.97, "dynamic": 0.5}[fusion]  # score 0.9 -> min(0.9, 0.5)
        assert info["rho"] == pytest.approx(expected_rho)
    assert not np.allclose(states["bottom_up"], states["static"])
    assert not np.allclose(states["static"], states["dynamic"])


def test_render_overlays_saliency_and_fixation():
    env = DashCamEnv(render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    env.step(np.array([0.0, 0.5, 0.5], np.float32))
    image = env.render()
    clip = default_dataset()[env.core.episodes[0].index]
    assert image.shape == (*clip.size, 3) and image.dtype == np.uint8
    assert not np.array_equal(image, clip.frames[1]) and first.shape == image.shape
    assert DashCamEnv().render() is None  # no render mode


@pytest.mark.parametrize("action, error, match", [
    (np.zeros(2, np.float32), ValueError, r"\(B, 3\)"),
    (np.array([np.nan, 0, 0], np.float32), ValueError, "NaN"),
])
def test_bad_actions(action, error, match):
    env = DashCamEnv()
    env.reset(seed=0)
    with pytest.raises(error, match=match):
        env.step(action)


def test_bad_construction_and_step_before_reset():
    with pytest.raises(ValueError, match="render_mode"):
        DashCamEnv(render_mode="human")
    with pytest.raises(ValueError, match="fusion"):
        AttentionObserver(light_model(), fusion="sum")
    with pytest.raises(RuntimeError, match="reset"):
        BatchDashCamEnv(default_dataset(), observer(), batch_size=1).step(np.zeros((1, 3)))
    with pytest.raises(ValueError, match="at least one clip"):
        BatchDashCamEnv([], observer())


def test_make_observer_uses_the_config():
    obs = make_observer(light_model(), EnvConfig(fusion="static", rho=0.6, cache_memory_mb=0))
    assert obs.fusion == "static" and obs.rho == 0.6 and obs.cache is None
