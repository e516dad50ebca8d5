"""The information reward max(-1, 1 + log2 p(label | score)): values worked by hand, and its place in the env's
total reward under ``information_weight``."""

import math

import numpy as np
import pytest
import torch

from drive.env import BatchDashCamEnv, EnvConfig, default_dataset, default_observer
from drive.env.rewards import information_reward
from drive.runs.preflight import env_problems


def test_information_reward_by_hand():
    score = torch.tensor([0.5, 1.0, 0.8, 0.25, 0.1, 0.5, 0.0, 0.75, 0.9])
    label = torch.tensor([1, 1, 1, 1, 1, 0, 0, 0, 0])
    expected = [0.0,  # chance, either label
                1.0,  # certain and right
                1 + math.log2(0.8),  # 0.678
                -1.0,  # p = 0.25: the floor exactly
                -1.0,  # p = 0.1: floored
                0.0, 1.0,  # a negative at chance, and certain of no accident
                -1.0,  # p(no accident) = 0.25
                -1.0]  # p = 0.1
    np.testing.assert_allclose(information_reward(score, label).numpy(), expected, atol=1e-6)
    assert information_reward(torch.tensor([0.0]), torch.tensor([1])).item() == -1.0  # log 0 floored, finite


def play(weight: float, actions: np.ndarray) -> tuple[list[np.ndarray], list[dict]]:
    env = BatchDashCamEnv(default_dataset(), default_observer(), EnvConfig(information_weight=weight),
                          batch_size=2, shuffle=False)
    env.reset(indices=[0, 1])
    out = [env.step(action) for action in actions]
    return [o[1] for o in out], [o[4] for o in out]


def test_the_env_adds_the_weighted_information_reward_and_nothing_else_changes():
    length = default_dataset()[0].num_frames
    actions = np.random.default_rng(0).uniform(-1, 1, (length, 2, 3)).astype(np.float32)
    off_rewards, off = play(0.0, actions)
    on_rewards, on = play(2.0, actions)
    for step, (a, b) in enumerate(zip(off, on)):
        label = torch.as_tensor(b["label"])
        expected = information_reward(torch.as_tensor(b["score"]), label).numpy()
        np.testing.assert_allclose(b["reward_information"], expected, atol=1e-6)
        assert not a["reward_information"].any()  # off: reported as 0
        for key in ("reward_anticipation", "reward_fixation", "score", "fixation"):
            np.testing.assert_array_equal(a[key], b[key])  # the same trajectory: the reward changes nothing seen
        np.testing.assert_allclose(on_rewards[step], off_rewards[step] + 2.0 * expected, atol=1e-5)
        np.testing.assert_allclose(off_rewards[step], a["reward_anticipation"] + a["reward_fixation"], atol=1e-6)


@pytest.mark.parametrize("weight", [-0.5, float("nan")])
def test_a_negative_or_nan_weight_is_refused(weight):
    assert any("env.information_weight" in p for p in env_problems(EnvConfig(information_weight=weight)))
