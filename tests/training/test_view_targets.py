"""agent.fixation_target: view. The fixation target is the candidate view of the next frame that the accident head
scores with the lowest anticipation loss: the candidates (bottom-up peaks worked by hand), the env's peek (the
same state the step itself then shows), the choice (argmin, ties to the agent's own point) and what the buffer
stores."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from drive.agent import AgentConfig, ReplayBuffer, SACAgent
from drive.agent.losses import anticipation_loss, anticipation_row_loss
from drive.env import BatchDashCamEnv, EnvConfig, default_dataset, default_observer
from drive.env.actions import action_to_fixation, fixation_to_action
from drive.env.fixation import road_ahead, saliency_peaks, view_candidates
from drive.seeding import seed_everything
from drive.training.rollout import collect_step, start, view_targets


def test_saliency_peaks_by_hand():
    saliency = np.array([[0.1, 0.2, 0.3, 0.9],
                         [0.8, 0.0, 0.7, 0.6]])
    # 20x40 frame: each cell 10x10 pixels, centred at ((j + 0.5) 10, (i + 0.5) 10)
    peaks = saliency_peaks(saliency, 3, (20, 40), spacing=5)
    np.testing.assert_allclose(peaks, [[35, 5], [5, 15], [25, 15]])
    # spacing 15: (35, 5) rules out (25, 5), (35, 15) and (25, 15) (10, 10 and 14.1 px away); (5, 15) comes next
    # and rules out the rest ((5, 5), (15, 15) and (15, 5)), so the last peak repeats
    np.testing.assert_allclose(saliency_peaks(saliency, 3, (20, 40), spacing=15), [[35, 5], [5, 15], [5, 15]])
    with pytest.raises(ValueError, match="count"):
        saliency_peaks(saliency, 0, (20, 40), 5)


def test_view_candidates_are_the_road_ahead_then_the_peaks():
    saliency = np.array([[0.1, 0.2, 0.3, 0.9],
                         [0.8, 0.0, 0.7, 0.6]])
    box = (0.0, 0.0, 20.0, 40.0)  # the whole 20x40 frame: the road ahead is (20, 10)
    np.testing.assert_allclose(view_candidates(saliency, (20, 40), box, 2, spacing=5), [[20, 10], [35, 5], [5, 15]])
    np.testing.assert_allclose(view_candidates(saliency, (20, 40), box, 0, spacing=5), [[20, 10]])  # view_peaks: 0


def test_anticipation_row_loss_by_hand_and_its_mean_is_the_loss():
    score = torch.tensor([0.5, 0.5, 0.9, 0.3])
    label = torch.tensor([1, 1, 0, -1])
    time = torch.tensor([2.0, 5.0, 1.0, 1.0])
    toa = torch.tensor([4.5, 4.5, -1.0, 3.0])
    rows, known = anticipation_row_loss(score, label, time, toa)
    np.testing.assert_allclose(rows[:3].numpy(), [math.exp(-1.5) * math.log(2), math.log(2), -math.log(0.1)],
                               rtol=1e-5)
    assert known.tolist() == [True, True, True, False]
    assert torch.isclose(rows[known].mean(), anticipation_loss(score, label, time, toa))
    _, known = anticipation_row_loss(score, label, time, toa, post_accident=False)
    assert known.tolist() == [True, False, True, False]  # the positive at t >= toa leaves the loss


def playing_env(batch_size=2):
    env = BatchDashCamEnv(default_dataset(), default_observer(), EnvConfig(fusion="static", rho=0.7),
                          batch_size=batch_size, shuffle=False)
    env.reset(indices=list(range(batch_size)))
    return env


def test_candidates_are_the_own_point_the_road_ahead_and_the_next_frames_peaks():
    env = playing_env()
    own = torch.tensor([[10.0, 20.0], [30.0, 5.0]])
    points = env.candidate_fixations(own, peaks=2)
    assert points.shape == (2, 4, 2)
    for slot, episode in enumerate(env.episodes):
        height, width = episode.clip.size
        torch.testing.assert_close(points[slot, 0], own[slot])
        np.testing.assert_allclose(points[slot, 1].numpy(), road_ahead((0, 0, height, width)))
        expected = saliency_peaks(episode.bottom_up[1, 0].numpy(), 2, (height, width), min(height, width) / 6)
        np.testing.assert_allclose(points[slot, 2:].numpy(), expected, rtol=1e-6)


def test_peek_shows_what_the_step_then_shows_and_steps_nothing():
    env = playing_env()
    rng = np.random.default_rng(0)
    for _ in range(3):
        action = rng.uniform(-1, 1, (2, 3)).astype(np.float32)
        boxes = torch.stack([e.box for e in env.episodes])
        own = action_to_fixation(torch.as_tensor(action[:, 1:]), boxes)
        points = torch.stack([own, own + 7.0, own - 3.0], dim=1)
        steps = [e.t for e in env.episodes]
        states, has_next = env.peek(points, (torch.as_tensor(action[:, 0]) + 1) / 2)
        assert [e.t for e in env.episodes] == steps and has_next.all()
        assert not torch.equal(states[:, 0], states[:, 1])  # where it looks changes the state
        obs, *_ = env.step(action)
        torch.testing.assert_close(states[:, 0], torch.as_tensor(obs))


class ReadsFirstFeature(torch.nn.Module):
    """A stand-in agent: its accident head's deterministic action rises with the state's first entry (times a
    sign) and never saturates, so which candidate it scores highest is known from the peeked states."""

    def __init__(self, sign: float):
        super().__init__()
        self.config = SimpleNamespace(view_peaks=2, post_accident_loss=True, fixation_target="view")
        self.sign, self.device = sign, torch.device("cpu")

    def policy(self, state, hidden=None, deterministic=False):
        mean = torch.tanh(torch.atan(self.sign * state[:, :1]) / 2).expand(-1, 3)
        return mean, None, mean, hidden


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_the_target_is_the_candidate_whose_score_has_the_lowest_loss(sign):
    env = playing_env()  # clip 0 a positive, clip 1 a negative
    action = np.zeros((2, 3), np.float32)
    boxes = torch.stack([e.box for e in env.episodes])
    own = action_to_fixation(torch.as_tensor(action[:, 1:]), boxes)
    points = env.candidate_fixations(own, 2)
    states, _ = env.peek(points, torch.full((2,), 0.5))
    target, mask = view_targets(env, ReadsFirstFeature(sign), action, None)
    assert mask.all()
    first = sign * states[:, :, 0]
    # a positive's loss falls with its score, a negative's rises: the highest and the lowest first feature win
    chosen = [int(first[0].argmax()), int(first[1].argmin())]
    for slot, k in enumerate(chosen):
        expected = fixation_to_action(points[slot, k][None], boxes[slot][None])[0]
        np.testing.assert_allclose(target[slot], expected.numpy(), atol=1e-6)


def test_ties_keep_the_agents_own_point_and_the_last_frame_has_no_target():
    env = playing_env()
    stand_in = ReadsFirstFeature(0.0)  # the same score for every view: every loss ties
    action = np.array([[0.0, 0.4, -0.2], [0.0, -0.6, 0.3]], np.float32)
    target, mask = view_targets(env, stand_in, action, None)
    np.testing.assert_allclose(target, action[:, 1:], atol=1e-5)
    assert mask.all()
    length = env.episodes[0].length
    for _ in range(length - 1):
        env.step(np.zeros((2, 3), np.float32))
    _, mask = view_targets(env, stand_in, np.zeros((2, 3), np.float32), None)
    assert not mask.any()  # the clips' last frames: nothing comes next to look at


def test_collection_stores_the_view_targets_under_fixation_target_view():
    seed_everything(0)
    env = BatchDashCamEnv(default_dataset(), default_observer(), EnvConfig(), batch_size=2, shuffle=False)
    config = AgentConfig(fixation_target="view", view_peaks=2, actor_update_interval=1)
    agent = SACAgent(env.state_dim, -np.ones(3), np.ones(3), config)
    buffer = ReplayBuffer(100, env.state_dim, 3, hidden_dim=64)
    rollout = start(env, agent, seed=0)
    length = env.episodes[0].length
    for _ in range(length):
        rollout, _ = collect_step(env, agent, buffer, rollout)
    data = buffer.state_dict()["data"]
    mask = data["gt_fixation_mask"].view(length, 2)
    assert mask[:-1].all() and not mask[-1].any()  # every step with a next frame; paper's mask: post-accident only
    targets = data["gt_fixation"].view(length, 2, 2)
    own = data["action"].view(length, 2, 3)[:, :, 1:]
    assert (targets.abs() <= 1).all()
    assert not torch.allclose(targets[:-1], own[:-1])  # some views beat the agent's own
    loss = agent.update(buffer.sample(16))["loss/fixation"]
    assert math.isfinite(loss) and loss > 0


@pytest.mark.parametrize("overrides, match", [
    ({"fixation_target": "gaze"}, "fixation_target must be one of"),
    ({"fixation_target": "view", "variant": "reinforce"}, "needs the fixation loss"),
    ({"fixation_target": "view", "use_fixation": False}, "needs the fixation loss"),
    ({"view_peaks": -1}, "view_peaks"),
])
def test_config_refuses_what_has_no_view_target(overrides, match):
    with pytest.raises(ValueError, match=match):
        AgentConfig(**overrides)
