"""``env=reference``: the reference's input standardisation (B24), its zero reward for the last step, and its
foveation, each a switch that leaves the default behaviour alone."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from drive.data import Clip
from drive.env import BatchDashCamEnv, DashCamEnv, EnvConfig, make_observer
from drive.vision.attention import AttentionObserver, BottomUpCache
from drive.vision.foveation import Foveator
from drive.vision.saliency import build_saliency_model

from ..tolerance import assert_close_to_scale

CONFIGS = Path(__file__).resolve().parents[2] / "configs" / "env"


class Probe(torch.nn.Module):
    """A stand-in saliency network that standardises like MLNet (ImageNet buffers) and returns what it computed:
    the standardised input as its 3 "features", so a test can read what the network saw."""

    out_channels = 3

    def __init__(self):
        super().__init__()
        self.register_buffer("mean", torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1), persistent=False)
        self.seen: list[torch.Tensor] = []

    def forward(self, images):
        x = (images - self.mean) / self.std
        self.seen.append(x.detach().clone())
        return x.mean(dim=1, keepdim=True), x


def reference_config() -> EnvConfig:
    default = OmegaConf.merge(OmegaConf.structured(EnvConfig), OmegaConf.load(CONFIGS / "default.yaml"))
    reference = OmegaConf.load(CONFIGS / "reference.yaml")
    reference.pop("defaults")
    return OmegaConf.to_object(OmegaConf.merge(default, reference))


def observer_for(model: torch.nn.Module, cfg: EnvConfig, **kwargs) -> AttentionObserver:
    """The observer the config describes (fusion, foveation and input normalisation)."""
    return AttentionObserver(model, fusion=cfg.fusion, rho=cfg.rho, margin=cfg.fusion_margin,
                             sigma=cfg.foveation_sigma, levels=cfg.foveation_levels, state_norm=cfg.state_norm,
                             pyramid_filters=cfg.pyramid_filters, foveation_weights=cfg.foveation_weights,
                             input_norm=cfg.input_norm, input_mean=cfg.dataset_mean, input_std=cfg.dataset_std,
                             **kwargs)


def light_model():
    torch.manual_seed(0)
    return build_saliency_model("light").eval()


# ------------------------------------------------------------------------------------------------ configuration


def test_reference_yaml_switches_everything_on_and_default_yaml_states_the_defaults():
    default = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(EnvConfig),
                                                  OmegaConf.load(CONFIGS / "default.yaml")))
    assert default == EnvConfig()
    assert (default.pyramid_filters, default.foveation_weights, default.input_norm, default.last_step_reward) == (
        "project", "analytic", "imagenet", True)
    assert default.dataset_mean == [0.218, 0.220, 0.209] and default.dataset_std == [0.277, 0.280, 0.277]
    cfg = reference_config()
    assert (cfg.pyramid_filters, cfg.foveation_weights, cfg.input_norm, cfg.last_step_reward) == (
        "reference", "reference", "dataset", False)
    assert cfg.dataset_mean == [0.218, 0.220, 0.209] and cfg.dataset_std == [0.277, 0.280, 0.277]


def test_make_observer_forwards_the_reference_switches():
    obs = make_observer(light_model(), reference_config())
    assert (obs.foveator.filters, obs.foveator.weights, obs.input_norm) == ("reference", "reference", "dataset")


# ------------------------------------------------------------------------------------------------ input normalisation

# A 4x6 frame letterboxed like DADA's: rows 0 and 3 are black padding; row 1 holds white and (51, 102, 153).
FRAME = np.zeros((1, 4, 6, 3), np.uint8)
FRAME[0, 1, 0] = 255
FRAME[0, 1, 1] = (51, 102, 153)

# (v / 255 - mean) / std per channel, worked out by hand with the DADA statistics (0.218, 0.220, 0.209) and
# (0.277, 0.280, 0.277): black -0.218 / 0.277 = -0.78700..., white 0.782 / 0.277 = 2.82310..., and
# (0.2, 0.4, 0.6) -> (-0.018 / 0.277, 0.18 / 0.28, 0.391 / 0.277).
DADA_BLACK = [-0.7870036101, -0.7857142857, -0.7545126354]
DADA_WHITE = [2.8231046931, 2.7857142857, 2.8555956679]
DADA_MID = [-0.0649819495, 0.6428571429, 1.4115523466]
IMAGENET_BLACK = [-2.1179039301, -2.0357142857, -1.8044444444]  # -mean / std with ImageNet's statistics


def seen_by_network(cfg: EnvConfig) -> np.ndarray:
    _, features = observer_for(Probe(), cfg, channels_last=False).bottom_up(FRAME)
    return features[0].numpy()  # (3, 4, 6): the Probe's features are its standardised input


def test_dataset_normalisation_from_the_formula():
    seen = seen_by_network(EnvConfig(input_norm="dataset"))
    np.testing.assert_allclose(seen[:, 1, 0], DADA_WHITE, atol=2e-6)
    np.testing.assert_allclose(seen[:, 1, 1], DADA_MID, atol=2e-6)
    for row, col in [(0, 0), (0, 5), (1, 2), (3, 3)]:  # padding and black content alike: not zero
        np.testing.assert_allclose(seen[:, row, col], DADA_BLACK, atol=2e-6)


def test_imagenet_normalisation_is_the_default():
    seen = seen_by_network(EnvConfig())
    np.testing.assert_allclose(seen[:, 0, 0], IMAGENET_BLACK, atol=2e-6)
    np.testing.assert_allclose(seen[:, 1, 0], [(1 - 0.485) / 0.229, (1 - 0.456) / 0.224, (1 - 0.406) / 0.225],
                               atol=2e-6)


def test_the_top_down_pass_foveates_the_standardised_frame():
    cfg = EnvConfig(input_norm="dataset", pyramid_filters="reference", foveation_weights="reference")
    probe = Probe()
    obs = observer_for(probe, cfg, channels_last=False)
    frames = np.random.default_rng(0).integers(0, 256, (1, 32, 48, 3), dtype=np.uint8)
    frames[:, :6] = 0  # a padding band
    bottom_up, features = obs.bottom_up(frames)
    images = torch.from_numpy(frames).permute(0, 3, 1, 2).float() / 255
    fix = torch.tensor([[30.0, 12.5]])
    obs.observe(images, bottom_up, features, fix, torch.tensor([0.97]))
    mean = torch.tensor([0.218, 0.220, 0.209]).view(1, 3, 1, 1)
    std = torch.tensor([0.277, 0.280, 0.277]).view(1, 3, 1, 1)
    expected = Foveator(filters="reference", weights="reference")((images - mean) / std, fix)
    np.testing.assert_allclose(probe.seen[-1].numpy(), expected.numpy(), atol=1e-5)


def test_dataset_normalisation_has_its_own_cache_entries():
    model = light_model()
    base = AttentionObserver(model, cache=BottomUpCache(64))
    dataset = AttentionObserver(model, input_norm="dataset", input_mean=[0.218, 0.220, 0.209],
                                input_std=[0.277, 0.280, 0.277])
    other = AttentionObserver(model, input_norm="dataset", input_mean=[0.5, 0.5, 0.5], input_std=[0.2, 0.2, 0.2])
    assert len({base.fingerprint, dataset.fingerprint, other.fingerprint}) == 3
    assert base.fingerprint == AttentionObserver(model).fingerprint  # the default key is unchanged


def test_dataset_normalisation_needs_statistics_and_a_standardising_network():
    with pytest.raises(ValueError, match="input_norm must be one of"):
        AttentionObserver(light_model(), input_norm="dada")
    with pytest.raises(ValueError, match="needs input_mean and input_std"):
        AttentionObserver(light_model(), input_norm="dataset")
    with pytest.raises(ValueError, match="3 values each"):
        AttentionObserver(light_model(), input_norm="dataset", input_mean=[0.2, 0.2], input_std=[0.3, 0.3, 0.3])

    class Bare(torch.nn.Module):
        out_channels = 3

        def forward(self, images):
            return images.mean(1, keepdim=True), images

    with pytest.raises(ValueError, match="`mean` and `std` buffers"):
        AttentionObserver(Bare(), input_norm="dataset", input_mean=[0.2] * 3, input_std=[0.3] * 3)


# ------------------------------------------------------------------------------------------------ last step


def short_clip(label: int) -> Clip:
    """3 frames of 48x112, the ground-truth fixation at the frame centre (56, 24) on every frame."""
    frames = np.random.default_rng(label).integers(0, 256, (3, 48, 112, 3), dtype=np.uint8)
    return Clip(video_id=f"short/{label}", frames=frames, fps=2.0, label=label, toa=1 if label else None,
                fixations=np.tile(np.float32([56.0, 24.0]), (3, 1)), fixation_mask=np.ones(3, bool))


def play_to_the_end(cfg: EnvConfig, label: int, single: bool, score: float = 0.0) -> tuple[list[float], dict]:
    """Rewards of a whole episode looking at the centre (action 0, 0) with accident score ``score`` in [0, 1]."""
    dataset = [short_clip(label)]
    observer = AttentionObserver(light_model())
    action = np.array([2 * score - 1, 0.0, 0.0], np.float32)
    if single:
        env = DashCamEnv(dataset, observer, cfg)
        env.reset(options={"clip_index": 0})
        steps = [env.step(action) for _ in range(3)]
        assert steps[-1][3]  # truncated at the clip's end
        return [s[1] for s in steps], steps[-1][4]
    env = BatchDashCamEnv(dataset, observer, cfg, batch_size=1, autoreset=False)
    env.reset(indices=[0])
    steps = [env.step(action[None]) for _ in range(3)]
    assert steps[-1][3][0]
    return [float(s[1][0]) for s in steps], {k: v[0] for k, v in steps[-1][4].items() if k.startswith("reward")}


@pytest.mark.parametrize("single", [False, True])
def test_the_last_step_earns_nothing_in_reference_mode(single):
    # A negative clip: a correct "no accident" earns the constant 0.25, and looking at the ground truth earns
    # exp(0) = 1, so each step pays 1.25 by default, the last one included (against the last frame's fixation).
    rewards, info = play_to_the_end(EnvConfig(), 0, single)
    np.testing.assert_allclose(rewards, [1.25, 1.25, 1.25], atol=1e-6)
    rewards, info = play_to_the_end(EnvConfig(last_step_reward=False), 0, single)
    np.testing.assert_allclose(rewards, [1.25, 1.25, 0.0], atol=1e-6)
    assert rewards[-1] == 0.0 and info["reward_anticipation"] == 0.0 and info["reward_fixation"] == 0.0


def test_the_last_step_under_the_whole_reference_config():
    # Negatives get no anticipation reward in reference mode, so only the fixation term is left: 1, 1, then 0.
    rewards, _ = play_to_the_end(reference_config(), 0, single=False)
    np.testing.assert_allclose(rewards, [1.0, 1.0, 0.0], atol=1e-6)
    # A positive with toa at step 1 (0.5 s at 2 fps), called an accident (score 1): the earliness weight is
    # expm1(0.5 - 0) / expm1(0.5) = 1 at t = 0 and 0 from toa on, plus 1 for the fixation each step. The
    # anticipation term of the last step is 0 anyway (toa is at most the last frame); the fixation term is not.
    rewards, _ = play_to_the_end(EnvConfig(strict_threshold=True, negative_reward="reference"), 1, False, 1.0)
    np.testing.assert_allclose(rewards, [2.0, 1.0, 1.0], atol=1e-6)
    rewards, _ = play_to_the_end(reference_config(), 1, False, 1.0)
    np.testing.assert_allclose(rewards, [2.0, 1.0, 0.0], atol=1e-6)


# ------------------------------------------------------------------------------------------------ whole episodes


def test_a_reference_episode_runs_and_batch_equals_single_envs():
    cfg = reference_config()
    dataset = [short_clip(1), short_clip(0)]
    shared = observer_for(light_model(), cfg)
    batch = BatchDashCamEnv(dataset, shared, cfg, batch_size=2, autoreset=False)
    obs_b, _ = batch.reset(indices=[0, 1])
    singles = [DashCamEnv(dataset, shared, cfg) for _ in range(2)]
    obs_s = [env.reset(options={"clip_index": i})[0] for i, env in enumerate(singles)]
    assert_close_to_scale(obs_b, np.stack(obs_s), 1e-4, "reset states")
    steps = np.random.default_rng(5).uniform(-1, 1, (dataset[0].num_frames, 2, 3)).astype(np.float32)
    default_env = BatchDashCamEnv(dataset, AttentionObserver(light_model()), EnvConfig(), batch_size=2,
                                  autoreset=False)
    default_env.reset(indices=[0, 1])
    differs = False
    for step in steps:
        obs_b, r_b, _, trunc_b, _ = batch.step(step)
        results = [env.step(a) for env, a in zip(singles, step, strict=True)]
        assert_close_to_scale(obs_b, np.stack([r[0] for r in results]), 1e-4, "states")
        np.testing.assert_allclose(r_b, [r[1] for r in results], atol=1e-6)
        assert np.isfinite(obs_b).all()
        obs_d, *_ = default_env.step(step)
        differs |= not np.allclose(obs_b, obs_d, atol=1e-4)
    assert trunc_b.all() and (r_b == 0).all()  # the last step pays nothing
    assert differs  # the reference observation (norm, pyramid, weights) is not the default one
