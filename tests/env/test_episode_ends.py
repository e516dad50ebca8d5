"""Whole episodes of clips of different lengths, the last observation of each, and the fixation scale."""

import numpy as np
import pytest
import torch

from drive.agent import AgentConfig, ReinforceAgent
from drive.agent.losses import fixation_loss
from drive.data.synthetic import SceneConfig, generate_clip
from drive.env import BatchDashCamEnv, EnvConfig, default_observer
from drive.env.actions import action_to_fixation
from drive.env.rewards import fixation_reward
from drive.seeding import derive_rng

SCENE = SceneConfig(size=(48, 112), observers=2)


def clips(lengths, labels=None):
    labels = labels or [i % 2 for i in range(len(lengths))]
    return [generate_clip(SCENE, derive_rng(1, "ends", i), n, 10.0, label, n - 3 if label else None,
                          video_id=f"c{i}") for i, (n, label) in enumerate(zip(lengths, labels, strict=True))]


def test_without_autoreset_each_slot_plays_to_its_own_end_and_reports_its_final_obs():
    env = BatchDashCamEnv(clips([4, 7]), default_observer(), batch_size=2, autoreset=False)
    obs, _ = env.reset(indices=[0, 1])
    actives, finals = [], []
    for _ in range(7):
        last = obs
        obs, reward, _, truncated, info = env.step(np.zeros((2, 3), np.float32))
        actives.append(info["active"].copy())
        if info["_final_obs"].any():
            slot = int(np.flatnonzero(info["_final_obs"])[0])
            finals.append(slot)
            assert np.abs(info["final_obs"][slot]).sum() > 0  # filled, not zeros
            np.testing.assert_array_equal(info["final_obs"][slot], obs[slot])  # the last state, kept
        if not info["active"].all():
            assert reward[~info["active"]].tolist() == [0.0]  # an ended slot earns nothing
            np.testing.assert_array_equal(obs[0], last[0])  # and stays put
    assert finals == [0, 1]  # clip 0 ends at step 4, clip 1 at step 7: the longer clip is played whole
    assert np.array(actives).sum(axis=0).tolist() == [4, 7]
    with pytest.raises(RuntimeError, match="episode is over"):
        env.step(np.zeros((2, 3), np.float32))


def test_reinforce_update_masks_the_steps_after_a_clip_ends():
    agent = ReinforceAgent(8, AgentConfig(variant="reinforce"), action_dim=3)
    rng = np.random.default_rng(0)
    steps, batch = 6, 2
    episode = {"obs": rng.normal(size=(steps, batch, 8)).astype(np.float32),
               "u": rng.normal(size=(steps, batch, 3)).astype(np.float32) * 0.1,
               "reward": rng.normal(size=(steps, batch)).astype(np.float32),
               "label": np.ones((steps, batch), np.int64), "time": np.tile(np.arange(steps)[:, None], batch) * 0.1,
               "toa": np.full((steps, batch), 0.5, np.float32), "gt_fixation": np.zeros((steps, batch, 2), np.float32),
               "gt_fixation_mask": np.ones((steps, batch), bool)}
    mask = np.ones((steps, batch), bool)
    mask[3:, 0] = False  # slot 0's clip ended after 3 steps
    padded = {**episode, "mask": mask}
    garbage = {**padded, "reward": np.where(mask, episode["reward"], 1e6).astype(np.float32),
               "obs": np.where(mask[..., None], episode["obs"], 50.0).astype(np.float32)}
    states = {k: v.clone() for k, v in agent.state_dict().items()}
    a = agent.update(padded)
    agent.load_state_dict(states)
    agent.policy_optim.state.clear()
    agent.value_optim.state.clear()
    b = agent.update(garbage)  # whatever the padded steps hold, they change nothing
    assert a == pytest.approx(b)


def test_fixation_loss_and_reward_measure_distance_in_the_same_frame_units():
    """On a letterboxed frame (picture 60% of the height) a vertical error weighs what it weighs in the reward."""
    box = torch.tensor([[48.0, 0.0, 144.0, 320.0]])  # (top, left, rows, cols) in a 240x320 frame
    size = (240, 320)
    target_action = torch.tensor([[0.2, -0.1]])
    predicted_action = torch.tensor([[0.2, 0.3]])  # 0.4 action units off vertically
    scale = torch.tensor([[320 / 320, 144 / 240]])
    loss = fixation_loss(predicted_action, target_action, torch.tensor([True]), scale)
    predicted, target = action_to_fixation(predicted_action, box), action_to_fixation(target_action, box)
    reward = fixation_reward(predicted, target, torch.tensor([True]), size, 10.0)
    d2 = float((((predicted - target) / torch.tensor([size[1], size[0]])) ** 2).sum())  # frame-normalised
    assert float(loss) == pytest.approx(d2, rel=1e-4)  # the loss is the reward's d^2
    assert float(reward) == pytest.approx(np.exp(-10 * d2), rel=1e-4)
    assert float(fixation_loss(predicted_action, target_action, torch.tensor([True]))) == pytest.approx(0.04)


def test_the_env_reports_the_fixation_scale_of_each_slot():
    from drive.data import Letterbox

    clip = clips([5])[0]
    boxed = Letterbox((96, 128)).frames(clip.frames)
    clip.frames = boxed
    rows = round(48 * 128 / 112)
    clip.meta["content_box"] = ((96 - rows) // 2, 0, rows, 128)
    env = BatchDashCamEnv([clip], default_observer(EnvConfig()), batch_size=1)
    _, info = env.reset(indices=[0])
    np.testing.assert_allclose(info["fixation_scale"], [[1.0, rows / 96]])
