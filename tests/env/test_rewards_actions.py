"""Rewards and action mapping on hand-computed cases."""

import math

import pytest
import torch

from drive.env.actions import action_to_fixation, action_to_score, fixation_to_action
from drive.env.rewards import anticipation_reward, earliness_weight, fixation_reward

LETTERBOX_BOX = torch.tensor([[107.0, 0.0, 266.0, 640.0]])  # DADA 330x792 letterboxed into 480x640


def test_earliness_weight_matches_the_reference_example():
    # (exp(4.5 - 2) - 1) / (exp(4.5) - 1) = 11.1825 / 89.0171 = 0.12562
    w = earliness_weight(torch.tensor([2.0]), torch.tensor([4.5]))
    assert w.item() == pytest.approx(math.expm1(2.5) / math.expm1(4.5)) and w.item() == pytest.approx(0.1256, abs=1e-4)
    assert earliness_weight(torch.tensor([0.0]), torch.tensor([4.5])).item() == pytest.approx(1.0)
    assert earliness_weight(torch.tensor([4.5, 6.0]), torch.tensor([4.5, 4.5])).tolist() == [0.0, 0.0]


def test_an_earliness_horizon_normalises_the_weight_over_its_last_seconds():
    toa = torch.full((5,), 6.8)
    t = torch.tensor([0.0, 3.7, 3.9, 5.8, 6.8])  # 6.8, 3.1, 2.9, 1.0 and 0 s before the accident
    w = earliness_weight(t, toa, horizon=3.0)
    assert w[:2].tolist() == [0.0, 0.0]  # more than 3 s before: nothing, however early
    assert w[2].item() == pytest.approx(math.expm1(2.9) / math.expm1(3.0), rel=1e-5)  # 0.90
    assert w[3].item() == pytest.approx(math.expm1(1.0) / math.expm1(3.0))
    assert w[4].item() == 0.0
    # a horizon beyond the clip is the paper's weight; None is the paper's weight, bit for bit as before
    assert torch.allclose(earliness_weight(t, toa, horizon=10.0), earliness_weight(t, toa))
    assert earliness_weight(t, toa)[0].item() == pytest.approx(1.0)
    r = anticipation_reward(torch.full((2,), 0.9), torch.ones(2), torch.tensor([0.0, 5.8]), torch.full((2,), 6.8),
                            horizon=3.0)
    assert r.tolist() == pytest.approx([0.0, math.expm1(1.0) / math.expm1(3.0)])


def test_toa_zero_gives_zero_not_nan():
    w = earliness_weight(torch.tensor([0.0, 1.0]), torch.tensor([0.0, 0.0]))
    assert w.tolist() == [0.0, 0.0]


@pytest.mark.parametrize("score, label, t, toa, negative, expected", [
    (0.9, 1, 2.0, 4.5, "constant", math.expm1(2.5) / math.expm1(4.5)),  # early correct alarm
    (0.9, 1, 5.0, 4.5, "constant", 0.0),  # correct but after the accident: no reward
    (0.2, 1, 2.0, 4.5, "constant", 0.0),  # missed positive
    (0.5, 1, 0.0, 4.5, "constant", 1.0),  # score == threshold counts as an alarm
    (0.2, 0, 2.0, 0.0, "constant", 0.25),  # correct on a negative
    (0.8, 0, 2.0, 0.0, "constant", 0.0),  # false alarm
    (0.2, 0, 2.0, 0.0, "reference", 0.0),  # the reference never rewards negatives
])
def test_anticipation_reward_cases(score, label, t, toa, negative, expected):
    r = anticipation_reward(torch.tensor([score]), torch.tensor([label]), torch.tensor([t]), torch.tensor([toa]),
                            negative_reward=negative, negative_weight=0.25)
    assert r.item() == pytest.approx(expected)


def test_strict_threshold_reproduces_the_reference():
    args = (torch.tensor([0.5]), torch.tensor([1]), torch.tensor([0.0]), torch.tensor([4.5]))
    assert anticipation_reward(*args, strict=True).item() == 0.0
    assert anticipation_reward(*args, strict=False).item() == pytest.approx(1.0)


def test_unknown_negative_reward_is_an_error():
    with pytest.raises(ValueError, match="negative_reward"):
        anticipation_reward(torch.tensor([0.1]), torch.tensor([0]), torch.tensor([0.0]), torch.tensor([0.0]),
                            negative_reward="mirror")


def test_fixation_reward_cases():
    size = (100, 200)  # H, W
    fix = torch.tensor([[50.0, 50.0], [50.0, 50.0], [50.0, 50.0]])
    target = torch.tensor([[50.0, 50.0], [70.0, 40.0], [0.0, 0.0]])
    valid = torch.tensor([True, True, False])
    r = fixation_reward(fix, target, valid, size, scale=10.0)
    # d^2 = (20/200)^2 + (10/100)^2 = 0.02 -> exp(-0.2)
    assert r.tolist() == pytest.approx([1.0, math.exp(-0.2), 0.0])


@pytest.mark.parametrize("action, point", [((0.0, 0.0), (320, 240)), ((1.0, 1.0), (639, 107)),
                                           ((-1.0, -1.0), (0, 372))])
def test_action_to_fixation_matches_scales_to_point(action, point):
    out = action_to_fixation(torch.tensor([action]), LETTERBOX_BOX)
    assert out[0].tolist() == pytest.approx(list(point))


def test_fixation_to_action_inverts_the_mapping_inside_the_box():
    actions = torch.tensor([[0.3, -0.4], [-0.9, 0.9]])
    points = action_to_fixation(actions, LETTERBOX_BOX.repeat(2, 1))
    assert torch.allclose(fixation_to_action(points, LETTERBOX_BOX.repeat(2, 1)), actions, atol=1e-6)
    assert action_to_score(torch.tensor([-1.0, 0.0, 1.0])).tolist() == [0.0, 0.5, 1.0]


def test_env_yaml_matches_the_schema():
    from pathlib import Path

    from omegaconf import OmegaConf

    from drive.env import EnvConfig

    root = Path(__file__).resolve().parents[2] / "configs" / "env"
    default = OmegaConf.merge(OmegaConf.structured(EnvConfig), OmegaConf.load(root / "default.yaml"))
    assert OmegaConf.to_object(default) == EnvConfig()  # the YAML states the defaults, nothing else
    reference = OmegaConf.load(root / "reference.yaml")
    reference.pop("defaults")
    cfg = OmegaConf.to_object(OmegaConf.merge(default, reference))
    assert (cfg.fusion, cfg.strict_threshold, cfg.negative_reward) == ("static", True, "reference")
