"""Cached Laplacian bands: a step's foveation from kept pyramids is bit for bit the foveation from scratch."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from drive.env import BatchDashCamEnv, EnvConfig
from drive.env.defaults import default_dataset, make_observer
from drive.vision.attention import AttentionObserver, BandCache, BottomUpCache, image_prints, to_tensor
from drive.vision.foveation import Foveator, band_memory_factor, binomial_taps, laplacian_pyramid, pyramid_elements
from drive.vision.saliency import build_saliency_model

SIZES = [(120, 288), (48, 112), (37, 53), (33, 65), (64, 96)]
SWITCHES = [("project", "analytic"), ("project", "reference"), ("reference", "analytic"),
            ("reference", "reference")]


def _fixations(generator, batch, height, width):
    # Inside, on the edge, fractional and outside the frame (clamped).
    x = torch.rand(batch, generator=generator) * (width + 20) - 10
    y = torch.rand(batch, generator=generator) * (height + 20) - 10
    return torch.stack([x, y], 1)


@pytest.mark.parametrize("filters,weights", SWITCHES)
@pytest.mark.parametrize("size", SIZES)
def test_collapse_at_a_pyramid_is_forward_bit_for_bit(filters, weights, size):
    generator = torch.Generator().manual_seed(hash(size) % 1000)
    images = torch.rand(5, 3, *size, generator=generator)
    fixations = _fixations(generator, 5, *size)
    foveator = Foveator(filters=filters, weights=weights)
    expected = foveator(images, fixations)
    assert torch.equal(foveator.collapse_at(*foveator.pyramid(images), fixations), expected)
    # Bands made in another batch (the clip's chunks), then gathered: the same numbers.
    bands, lowpass = foveator.pyramid(torch.cat([images.flip(0), images]))
    order = [4, 6, 2, 8, 0]  # image k is row 5 + k, or row 4 - k of the flipped copy
    gathered = [torch.cat([band[k:k + 1] for k in order]) for band in bands]
    low = torch.cat([lowpass[k:k + 1] for k in order])
    assert torch.equal(foveator.collapse_at(gathered, low, fixations), expected)
    assert torch.equal(foveator.collapse_at(*foveator.pyramid(images), fixations, weights_one=True),
                       foveator(images, fixations, weights_one=True))


def test_collapse_at_checks_its_inputs():
    foveator = Foveator(levels=3)
    bands, lowpass = foveator.pyramid(torch.rand(2, 3, 16, 24))
    with pytest.raises(ValueError, match="bands"):
        foveator.collapse_at(bands[:2], lowpass, torch.zeros(2, 2))
    with pytest.raises(ValueError, match="B = 2"):
        foveator.collapse_at(bands, lowpass, torch.zeros(3, 2))
    with pytest.raises(ValueError, match="NaN"):
        foveator.collapse_at(bands, lowpass, torch.full((2, 2), float("nan")))


@pytest.mark.parametrize("filters", ["project", "reference"])
@pytest.mark.parametrize("size", SIZES)
def test_pyramid_elements_count_what_the_pyramid_holds(filters, size):
    bands, lowpass = laplacian_pyramid(torch.zeros(1, 1, *size), 5, binomial_taps(), filters)
    assert pyramid_elements(*size, 5, filters) == sum(t.numel() for t in (*bands, lowpass))
    assert band_memory_factor(*size, 5, filters) == pyramid_elements(*size, 5, filters) / (size[0] * size[1])


def test_documented_memory_factors():
    assert band_memory_factor(120, 288) == 4 / 3
    assert band_memory_factor(480, 640) == pytest.approx(1.3330, abs=1e-4)
    assert band_memory_factor(37, 53) == pytest.approx(1.3590, abs=1e-4)
    assert band_memory_factor(120, 288, filters="reference") == pytest.approx(1.3326, abs=1e-4)


def _model():
    torch.manual_seed(0)
    return build_saliency_model("light").eval()


def _clip(seed, frames=6, size=(48, 112)):
    return np.random.default_rng(seed).integers(0, 256, (frames, *size, 3), dtype=np.uint8)


@pytest.mark.parametrize("filters,weights", SWITCHES)
@pytest.mark.parametrize("input_norm", ["imagenet", "dataset"])
def test_observer_with_band_cache_gives_the_same_states(filters, weights, input_norm):
    model = _model()
    kwargs = dict(pyramid_filters=filters, foveation_weights=weights, input_norm=input_norm,
                  input_mean=[0.2, 0.3, 0.4], input_std=[0.25, 0.2, 0.3], chunk=4)
    plain = AttentionObserver(model, cache=BottomUpCache(64), **kwargs)
    banded = AttentionObserver(model, cache=BottomUpCache(64), band_cache=BandCache(64), **kwargs)
    clips = [_clip(1), _clip(2, frames=5)]
    for clip in clips:
        assert all(torch.equal(a, b) for a, b in zip(plain.bottom_up(clip), banded.bottom_up(clip), strict=True))
    assert len(banded.band_cache) == 2
    outside = _clip(3, frames=1)[0]  # a frame of no loaded clip: foveated from scratch beside the kept ones
    generator = torch.Generator().manual_seed(0)
    for rows in ([(0, 1), (1, 4), (0, 5), (1, 0)], [(0, 2), (None, 0), (1, 3)], [(None, 0)]):
        frames = np.stack([outside if c is None else clips[c][t] for c, t in rows])
        images = to_tensor(torch.as_tensor(frames), "cpu")
        bottom, features = plain.saliency(images)
        fixations = _fixations(generator, len(rows), 48, 112)
        rho = torch.rand(len(rows), generator=generator)
        before = banded.band_cache.hits
        a = plain.observe(images, bottom, features, fixations, rho)
        b = banded.observe(images, bottom, features, fixations, rho)
        assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])
        assert banded.band_cache.hits - before == sum(c is not None for c, _ in rows)


def test_band_cache_keeps_to_its_bound():
    model = _model()
    clip = _clip(4, frames=6)
    entry = int(clip.size * (4 * band_memory_factor(48, 112) + 1))  # float32 bands and the uint8 frames
    observer = AttentionObserver(model, cache=None, band_cache=BandCache(2.5 * entry / 2**20))
    observer.bottom_up(clip)
    assert observer.band_cache.nbytes == entry
    for seed in (5, 6, 7):
        observer.bottom_up(_clip(seed, frames=6))
        assert observer.band_cache.nbytes <= observer.band_cache.limit
    assert len(observer.band_cache) == 2  # the two most recent
    too_small = AttentionObserver(model, cache=None, band_cache=BandCache(0.9 * entry / 2**20))
    too_small.bottom_up(clip)
    assert len(too_small.band_cache) == 0 and too_small.band_cache.nbytes == 0
    images = to_tensor(torch.as_tensor(clip[:2]), "cpu")
    bottom, features = too_small.saliency(images)
    fixations, rho = torch.tensor([[3.0, 4.0], [100.0, 40.0]]), torch.full((2,), 0.5)
    plain = AttentionObserver(model, cache=None)
    a, b = plain.observe(images, bottom, features, fixations, rho), too_small.observe(images, bottom, features,
                                                                                      fixations, rho)
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])
    with pytest.raises(ValueError, match="memory_mb"):
        BandCache(-1)


def test_same_frames_in_two_clips_and_a_changed_clip():
    model = _model()
    observer = AttentionObserver(model, cache=BottomUpCache(64), band_cache=BandCache(64))
    clip = _clip(8, frames=4)
    repeated = np.concatenate([clip[2:], clip[:2]])  # the same frames in another order: another clip
    observer.bottom_up(clip)
    observer.bottom_up(repeated)
    observer.bottom_up(clip)  # seen: kept once, not recomputed
    assert len(observer.band_cache) == 2
    found = observer.band_cache.find(to_tensor(torch.as_tensor(clip), "cpu"))
    for (entry, t), frame in zip(found, clip, strict=True):
        assert torch.equal(entry.frames[t], torch.as_tensor(frame))
    changed = clip.copy()
    changed[1, 7, 10, 0] ^= 1  # one value of one frame, off the digest's grid (every row, every third column)
    images = to_tensor(torch.as_tensor(changed[1:2]), "cpu")
    assert image_prints(images) == image_prints(to_tensor(torch.as_tensor(clip[1:2]), "cpu"))
    assert observer.band_cache.find(images) == [None]  # the whole frame is compared


def test_make_observer_passes_the_band_cache_setting():
    model = _model()
    assert make_observer(model, EnvConfig()).band_cache is None  # off by default
    observer = make_observer(model, EnvConfig(band_cache_memory_mb=16))
    assert isinstance(observer.band_cache, BandCache) and observer.band_cache.limit == 16 * 2**20


@pytest.mark.parametrize("config", [EnvConfig(), EnvConfig(fusion="static", pyramid_filters="reference",
                                                           foveation_weights="reference", input_norm="dataset")],
                         ids=["default", "reference-switches"])
def test_env_episodes_are_identical_with_the_band_cache(config):
    dataset = default_dataset()
    runs = []
    for memory in (0.0, 64.0):
        cfg = EnvConfig(**{**config.__dict__, "band_cache_memory_mb": memory})
        env = BatchDashCamEnv(dataset, make_observer(_model(), cfg), cfg, batch_size=3, autoreset=True)
        rng = np.random.default_rng(0)
        obs, _ = env.reset(seed=0)
        trace = [obs]
        for _ in range(2 * dataset[0].num_frames + 3):  # every clip, some of them twice
            obs, reward, _, _, info = env.step(rng.uniform(-1, 1, (3, 3)).astype(np.float32))
            trace += [obs, reward, info["final_obs"]]
        runs.append((trace, env.observer.band_cache))
    (plain, _), (banded, cache) = runs
    assert all(np.array_equal(a, b) for a, b in zip(plain, banded, strict=True))
    assert cache.hits > 0 and len(cache) == len(dataset)
