"""The paper's sparse fixation supervision I[t > t_a]: the fixation reward and the reported ground-truth mask
(which the fixation loss reads from the replay buffer) only strictly after the accident step, none on negatives."""

import numpy as np
import pytest
import torch

from drive.env import BatchDashCamEnv, EnvConfig, default_dataset, default_observer
from drive.env.rewards import fixation_indicator


def play(supervision: str, actions: np.ndarray) -> list[dict]:
    """One pass over the default clips' first two (a positive with toa 18 and a negative), the same actions."""
    env = BatchDashCamEnv(default_dataset(), default_observer(), EnvConfig(fixation_supervision=supervision),
                          batch_size=2, shuffle=False)
    _, first = env.reset(indices=[0, 1])
    infos = [first]
    for action in actions:
        infos.append(env.step(action)[4])
    return infos


def test_paper_supervision_covers_only_the_steps_after_the_accident():
    dataset = default_dataset()
    positive, negative = dataset[0], dataset[1]
    assert positive.label == 1 and negative.label == 0
    k, length = positive.toa, positive.num_frames
    actions = np.random.default_rng(0).uniform(-1, 1, (length, 2, 3)).astype(np.float32)
    dense, paper = play("dense", actions), play("paper", actions)
    assert paper[0]["gt_fixation_mask"].tolist() == [False, False]  # reset reports step 0
    for step in range(length):
        d, p = dense[step + 1], paper[step + 1]  # the info of the step taken at `step`
        assert d["step"].tolist() == p["step"].tolist() == [step, step]
        np.testing.assert_array_equal(d["reward_fixation"] > 0, d["gt_fixation_mask"])  # dense: where data has it
        np.testing.assert_array_equal(p["reward_anticipation"], d["reward_anticipation"])
        assert not p["gt_fixation_mask"][1] and p["reward_fixation"][1] == 0  # the negative: never
        if step <= k:  # I[t > t_a] is strict: nothing up to and including the accident step
            assert not p["gt_fixation_mask"][0] and p["reward_fixation"][0] == 0, step
        else:  # unchanged after it
            assert p["gt_fixation_mask"][0] == d["gt_fixation_mask"][0], step
            assert p["reward_fixation"][0] == d["reward_fixation"][0], step
    dense_mask = np.array([info["gt_fixation_mask"] for info in dense[1:]])
    paper_mask = np.array([info["gt_fixation_mask"] for info in paper[1:]])
    assert dense_mask[:k + 1, 0].sum() > 10 and dense_mask[:, 1].sum() > 10  # the synthetic masks are dense
    assert paper_mask[k + 1:, 0].sum() > 0 and paper_mask.sum() == dense_mask[k + 1:, 0].sum()


def test_the_indicator_itself():
    step = torch.tensor([0, 17, 18, 19, 23, 19])
    toa = torch.tensor([18, 18, 18, 18, 18, -1])
    label = torch.tensor([1, 1, 1, 1, 1, 0])
    assert fixation_indicator(step, toa, label, "paper").tolist() == [False, False, False, True, True, False]
    assert fixation_indicator(step, toa, label, "dense").all()
    with pytest.raises(ValueError, match="fixation_supervision"):
        fixation_indicator(step, toa, label, "sparse")


def test_dense_is_the_default():
    assert EnvConfig().fixation_supervision == "dense"
