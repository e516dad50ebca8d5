"""Fixation sources (``env.fixation_source``): where the env foveates the next frame, the agent's action aside."""

import numpy as np
import pytest
import torch

from drive.data import Clip
from drive.env import FIXATION_SOURCES, BatchDashCamEnv, DashCamEnv, EnvConfig, default_dataset
from drive.env.actions import action_to_fixation
from drive.env.fixation import hazard_row, source_fixations, source_problems
from drive.evaluation.explanation import target_user
from drive.vision.attention import AttentionObserver, to_tensor
from drive.vision.saliency import build_saliency_model

H, W = 32, 64
AHEAD = [32.0, 16.0]  # the road ahead of a full 32 x 64 frame: its centre (W / 2, H / 2)


@pytest.fixture(scope="module")
def observer():
    torch.manual_seed(0)
    return AttentionObserver(build_saliency_model("light").eval())


def hand_clip(label=1, onset=2, boxes=True, mask=(True, False, True, False, True), meta=None) -> Clip:
    """Five frames; the hazard (row 1 of the boxes) is visible at frames 1, 2 and 4 (not 3) with centres
    (12, 6), (15, 8) and (45, 20); the drivers fixate (10 + k, 20 + k) at frame k where ``mask`` holds."""
    rng = np.random.default_rng(0)
    steps = len(mask)
    truth = np.zeros((steps, 2, 6), np.float32)
    truth[:, 0] = [50, 2, 60, 10, 1, 0]  # another road user, visible throughout
    truth[1, 1] = [8, 4, 16, 8, 1, 0]
    truth[2, 1] = [10, 4, 20, 12, 1, 0]
    truth[4, 1] = [40, 16, 50, 24, 1, 0]
    fixations = np.array([[10 + k, 20 + k] for k in range(steps)], np.float32)
    mask = np.array(mask)
    fixations[~mask] = 0
    extra = {"onset": onset if label else None}
    if boxes:
        extra["boxes"] = truth
    return Clip(video_id=f"hand/{label}", frames=rng.integers(0, 255, (steps, H, W, 3), dtype=np.uint8), fps=2.0,
                label=label, toa=steps - 1 if label else None, fixations=fixations, fixation_mask=mask,
                meta=extra if meta is None else meta)


def played(clips, observer, actions, batch=1, seed=None, **config):
    """info["fixation"], info["policy_fixation"], the observations and the rewards of one pass over ``clips``."""
    env = BatchDashCamEnv(clips, observer, EnvConfig(cache_memory_mb=0, **config), batch_size=batch, shuffle=False,
                          autoreset=False)
    obs, _ = env.reset(seed=seed, indices=list(range(batch)))
    out = {"fixation": [], "policy_fixation": [], "obs": [obs], "reward": []}
    for action in actions:
        obs, reward, _, _, info = env.step(np.tile(action, (batch, 1)))
        out["fixation"].append(info["fixation"])
        out["policy_fixation"].append(info["policy_fixation"])
        out["obs"].append(obs)
        out["reward"].append(reward)
    return {k: np.stack(v, axis=1) for k, v in out.items()}  # (B, T, ...)


def agent_actions(steps, seed=1):
    return np.random.default_rng(seed).uniform(-1, 1, (steps, 3)).astype(np.float32)


def test_each_source_gives_its_worked_sequence():
    # Step t foveates frame k = min(t + 1, 4): k = 1, 2, 3, 4, 4.
    clip = hand_clip()
    np.testing.assert_allclose(source_fixations("hazard_oracle", clip),
                               # onset 2: frame 1 (box visible, before the onset) the road ahead; frame 2 its
                               # centre; frame 3 not visible: the previous; frame 4 and the last step: (45, 20)
                               [AHEAD, [15, 8], [15, 8], [45, 20], [45, 20]])
    np.testing.assert_allclose(source_fixations("hazard_oracle", hand_clip(onset=1)),
                               [[12, 6], [15, 8], [15, 8], [45, 20], [45, 20]])
    for no_hazard in (hand_clip(label=0), hand_clip(onset=None)):  # a negative, a positive without a hazard
        np.testing.assert_allclose(source_fixations("hazard_oracle", no_hazard), [AHEAD] * 5)
    # mask T F T F T: frame 1 has none (the road ahead before the first), 2 -> (12, 22), 3 none (kept), 4 (14, 24)
    np.testing.assert_allclose(source_fixations("human", clip), [AHEAD, [12, 22], [12, 22], [14, 24], [14, 24]])
    np.testing.assert_allclose(source_fixations("road_ahead", clip), [AHEAD] * 5)
    letterboxed = hand_clip(meta={"content_box": (8, 0, 20, 64)})  # rows 8..27 show the picture
    np.testing.assert_allclose(source_fixations("road_ahead", letterboxed), [[32, 18]] * 5)
    assert source_fixations("policy", clip) is None


def test_the_salient_peak_is_each_next_frames_highest_bottom_up_cell():
    # 2 x 4 maps of a 32 x 64 frame: a cell (i, j) stands for ((j + 0.5) * 16, (i + 0.5) * 16)
    maps = np.zeros((5, 2, 4))
    for k, (i, j) in enumerate([(0, 0), (1, 3), (0, 2), (1, 0), (0, 1)]):
        maps[k, i, j] = 1.0
    maps[2, 1, 1] = 0.5  # a lower peak is not the one looked at
    # step t looks at frame k = 1, 2, 3, 4, 4: the peaks (1, 3), (0, 2), (1, 0), (0, 1), (0, 1)
    np.testing.assert_allclose(source_fixations("salient_peak", hand_clip(), bottom_up=maps),
                               [[56, 24], [40, 8], [8, 24], [24, 8], [24, 8]])
    with pytest.raises(ValueError, match="needs the clip's \\(T=5, h, w\\) bottom-up maps, got None"):
        source_fixations("salient_peak", hand_clip())


def test_the_env_looks_at_the_salient_peak_of_its_own_bottom_up_maps(observer):
    clip, actions = hand_clip(label=0, boxes=False), agent_actions(5)  # no ground truth needed: real data allows it
    peak = played([clip], observer, actions, fixation_source="salient_peak")
    bottom_up, _ = observer.bottom_up(clip.frames)
    np.testing.assert_allclose(peak["fixation"][0], source_fixations("salient_peak", clip,
                                                                     bottom_up=bottom_up[:, 0].numpy()), atol=1e-5)
    policy = played([clip], observer, actions)
    np.testing.assert_array_equal(peak["policy_fixation"], policy["fixation"])
    np.testing.assert_array_equal(peak["reward"], policy["reward"])


def test_the_hazard_is_the_explanation_metrics_target():
    for clip in default_dataset():
        row, role = target_user(clip.meta, clip.label)
        assert hazard_row(clip) == (row if role == 1 else None)
    assert hazard_row(hand_clip()) == 1


def test_the_env_foveates_at_the_source_and_rewards_the_agents_own_fixation(observer):
    clip, actions = hand_clip(), agent_actions(5)
    oracle = played([clip], observer, actions, fixation_source="hazard_oracle")
    policy = played([clip], observer, actions)
    np.testing.assert_allclose(oracle["fixation"][0], source_fixations("hazard_oracle", clip), atol=1e-5)
    np.testing.assert_array_equal(oracle["policy_fixation"], policy["fixation"])  # the agent's own
    np.testing.assert_array_equal(oracle["reward"], policy["reward"])  # reward on its own fixation
    assert not np.allclose(oracle["obs"][0, 1:], policy["obs"][0, 1:])  # the states look elsewhere
    # road_ahead looks where the fixation action (0, 0) lands: the same states as a policy acting so
    ahead = played([clip], observer, actions, fixation_source="road_ahead")
    centred = played([clip], observer, actions * [1, 0, 0])
    np.testing.assert_array_equal(ahead["obs"], centred["obs"])
    np.testing.assert_array_equal(ahead["reward"], policy["reward"])


def test_policy_is_the_agents_fixation_as_before(observer):
    # The states the env made before the switch existed, rebuilt from the observer: frame 0 bottom-up only, frame
    # t + 1 foveated at the fixation the action at t names, fused with the rho its score gives.
    clip, actions = hand_clip(), agent_actions(5)
    out = played([clip], observer, actions, fixation_source="policy")
    bottom_up, features = observer.bottom_up(clip.frames)
    expected, _ = observer.observe(None, bottom_up[:1], features[:1], None, torch.zeros(1))
    states = [expected[0]]
    box = torch.tensor([[0, 0, H, W]], dtype=torch.float32)
    for t in range(4):
        a = torch.as_tensor(actions[t:t + 1])
        point = action_to_fixation(a[:, 1:], box)
        np.testing.assert_array_equal(out["fixation"][0, t], point[0].numpy())
        state, _ = observer.observe(to_tensor(torch.as_tensor(clip.frames[t + 1:t + 2]), observer.device),
                                    bottom_up[t + 1:t + 2], features[t + 1:t + 2], point,
                                    observer.next_rho((a[:, 0] + 1) / 2))
        states.append(state[0])
    np.testing.assert_array_equal(out["obs"][0, :5], torch.stack(states).numpy())
    np.testing.assert_array_equal(out["fixation"], out["policy_fixation"])


def test_the_random_walk_is_reproducible_with_the_seed(observer):
    clips = [hand_clip(), hand_clip(label=0)]
    walk = [source_fixations("random_walk", clips[0], seed=s) for s in (3, 3, 4)]
    np.testing.assert_array_equal(walk[0], walk[1])
    assert not np.allclose(walk[0], walk[2])
    assert (walk[0] >= 0).all() and (walk[0][:, 0] <= W - 1).all() and (walk[0][:, 1] <= H - 1).all()
    steps = np.diff(np.vstack([AHEAD, source_fixations("random_walk", clips[0], walk_step=0.0)]), axis=0)
    assert not steps.any()  # no step size: it stays on the road ahead
    wide = source_fixations("random_walk", clips[0], seed=3, walk_step=1e4)  # clipped to the frame
    assert set(wide[:, 0]) <= {0.0, W - 1.0} and set(wide[:, 1]) <= {0.0, H - 1.0}
    # in the env: seeded by reset(seed=...), or by env.fixation_seed; a clip's walk does not depend on its batch
    actions = agent_actions(5)
    a = played(clips, observer, actions, batch=2, seed=3, fixation_source="random_walk")["fixation"]
    b = played(clips[1:], observer, actions, seed=3, fixation_source="random_walk")["fixation"]
    c = played(clips, observer, actions, batch=2, seed=4, fixation_source="random_walk")["fixation"]
    d = played(clips, observer, actions, batch=2, fixation_source="random_walk", fixation_seed=3)["fixation"]
    np.testing.assert_allclose(a[0], walk[0], atol=1e-5)
    np.testing.assert_array_equal(a[1], b[0])
    np.testing.assert_array_equal(a, d)
    assert not np.allclose(a, c)


def test_a_clip_without_the_truth_is_refused_before_compute(observer, monkeypatch):
    calls = []
    monkeypatch.setattr(observer, "bottom_up", lambda frames: calls.append(1))
    for source, clip, message in (
            ("hazard_oracle", hand_clip(boxes=False), r"clip hand/1 has no road-user boxes .*not available on real"),
            ("hazard_oracle", hand_clip(meta={"boxes": np.zeros((5, 1, 6))}), r"has no events \(the hazard's onset"),
            ("human", hand_clip(mask=(False,) * 5), "clip hand/1 has none")):
        env = BatchDashCamEnv([clip], observer, EnvConfig(fixation_source=source), batch_size=1)
        with pytest.raises(ValueError, match=message):
            env.reset()
        assert len(source_problems(env.config, [clip])) == 1
    assert not calls  # refused before the saliency pass
    with pytest.raises(ValueError, match="env.fixation_source='hazard' is unknown; choose one of policy, human, "
                                         "hazard_oracle, road_ahead, random_walk, salient_peak"):
        BatchDashCamEnv([hand_clip()], observer, EnvConfig(fixation_source="hazard"))
    assert source_problems(EnvConfig(fixation_source="humans"))[0].startswith("env.fixation_source='humans'")
    assert source_problems(EnvConfig(fixation_walk_step=-1.0)) and not source_problems(EnvConfig())
    assert set(FIXATION_SOURCES) == {"policy", "human", "hazard_oracle", "road_ahead", "random_walk", "salient_peak"}


def test_the_gymnasium_env_seeds_the_walk_with_reset():
    runs = []
    for seed in (5, 5, 6):
        env = DashCamEnv(config=EnvConfig(fixation_source="random_walk"))
        env.reset(seed=seed, options={"clip_index": 0})
        runs.append([env.step(np.zeros(3, np.float32))[4]["fixation"] for _ in range(3)])
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.allclose(runs[0], runs[2])


def test_preflight_names_the_source_and_the_missing_truth(tiny_root, tmp_path, monkeypatch):
    from drive.data import DataConfig
    from drive.runs.preflight import PreflightError
    from drive.training import env_learner
    from drive.training.env_learner import TrainConfig, check_train

    absent = TrainConfig(data=DataConfig(root=str(tmp_path / "absent"), synthetic_preset=None), device="cpu")
    absent.env.fixation_source = "oracle"
    with pytest.raises(PreflightError, match="env.fixation_source='oracle' is unknown; choose one of policy"):
        check_train(absent, None)
    cfg = TrainConfig(data=DataConfig(root=str(tiny_root), frame_interval=3, synthetic_preset=None), device="cpu")
    cfg.env.fixation_source = "hazard_oracle"
    check_train(cfg, None)  # synthetic data has the truth
    monkeypatch.setattr(env_learner, "open_split", lambda data, split, **kw: [hand_clip(boxes=False)])
    with pytest.raises(PreflightError, match="hazard_oracle looks at the hazard's box .* has no road-user boxes"):
        check_train(cfg, None)


def test_a_restored_env_continues_the_same_walk(observer):
    config = EnvConfig(cache_memory_mb=0, fixation_source="random_walk")
    env = BatchDashCamEnv([hand_clip()], observer, config, batch_size=1, shuffle=False, autoreset=False)
    env.reset(seed=3, indices=[0])
    env.step(np.zeros((1, 3), np.float32))
    snapshot = env.snapshot()
    again = BatchDashCamEnv([hand_clip()], observer, config, batch_size=1, shuffle=False, autoreset=False)
    again.restore(snapshot)  # a fresh env, never seeded: the walk's seed comes with the snapshot
    for _ in range(3):
        a, b = (e.step(np.zeros((1, 3), np.float32))[4]["fixation"] for e in (env, again))
        np.testing.assert_array_equal(a, b)
