"""Attention fusion, the pooled state and the bottom-up cache on hand-computed values."""

import numpy as np
import pytest
import torch

from drive.vision.attention import (
    BottomUpCache,
    dynamic_rho,
    frames_key,
    fuse,
    minmax,
    model_fingerprint,
    pool_state,
)


def test_minmax_maps_each_map_to_unit_range():
    maps = torch.tensor([[[[2.0, 4.0], [6.0, 10.0]]], [[[-1.0, -1.0], [1.0, 3.0]]]])
    out = minmax(maps)
    assert out[0, 0].flatten().tolist() == pytest.approx([0.0, 0.25, 0.5, 1.0], abs=1e-6)
    assert out[1, 0].flatten().tolist() == pytest.approx([0.0, 0.0, 0.5, 1.0], abs=1e-6)


def test_fuse_and_dynamic_rho():
    bu, td = torch.zeros(2, 1, 1, 2), torch.ones(2, 1, 1, 2)
    out = fuse(bu, td, torch.tensor([0.25, 0.9]))
    assert out[:, 0, 0, 0].tolist() == pytest.approx([0.25, 0.9])
    assert dynamic_rho(torch.tensor([0.2, 0.7]), 0.5).tolist() == pytest.approx([0.2, 0.5])


def test_pool_state_max_and_average_halves():
    saliency = torch.tensor([[[[1.0, 0.0], [0.5, 0.5]]]])  # (1, 1, 2, 2)
    features = torch.tensor([[[[2.0, 8.0], [4.0, 2.0]], [[-1.0, -1.0], [-2.0, -4.0]]]])  # (1, 2, 2, 2)
    # weighted channel 0: [2, 0, 2, 1] -> max 2, mean 1.25; channel 1: [-1, 0, -1, -2] -> max 0, mean -1
    raw = pool_state(saliency, features, normalize=False)
    assert raw[0].tolist() == pytest.approx([2.0, 0.0, 1.25, -1.0])
    normed = pool_state(saliency, features, normalize=True)[0]
    assert normed[:2].tolist() == pytest.approx([1.0, 0.0])
    assert normed[2:].tolist() == pytest.approx([1.25 / np.hypot(1.25, 1.0), -1.0 / np.hypot(1.25, 1.0)])


def test_cache_is_a_bounded_lru():
    value = (torch.zeros(4, 1, 8, 8), torch.zeros(4, 3, 8, 8))  # 4 KiB of float32
    cache = BottomUpCache(memory_mb=10 / 1024)  # room for two values
    for key in "abc":
        cache.put(key, value)
    assert cache.get("a") is None and cache.get("b") is not None and cache.get("c") is not None
    cache.get("b")
    cache.put("d", value)  # evicts c, the least recently used
    assert cache.get("c") is None and cache.get("b") is not None
    assert (cache.hits, cache.misses) == (4, 2)


def test_disk_cache_round_trip(tmp_path):
    value = (torch.rand(3, 1, 4, 5), torch.rand(3, 2, 4, 5))
    BottomUpCache(1, tmp_path).put("k", value)
    assert not list(tmp_path.glob(".*partial"))  # written atomically
    got = BottomUpCache(1, tmp_path).get("k")
    torch.testing.assert_close(got[0], value[0])
    torch.testing.assert_close(got[1], value[1])


def test_keys_depend_on_model_weights_and_frame_content():
    model = torch.nn.Conv2d(1, 1, 1)
    before = model_fingerprint(model)
    with torch.no_grad():
        model.weight.add_(1.0)
    assert model_fingerprint(model) != before
    frames = np.zeros((2, 4, 4, 3), np.uint8)
    changed = frames.copy()
    changed[1, 2, 2, 0] = 1
    assert frames_key(frames, before) != frames_key(changed, before)
    assert frames_key(frames, before) != frames_key(frames, "other-model")
    assert frames_key(frames, before) == frames_key(frames.copy(), before)


def test_channels_last_observer_matches_the_default_layout():
    from drive.vision.attention import AttentionObserver
    from drive.vision.saliency import build_saliency_model

    torch.manual_seed(0)
    model = build_saliency_model("light")
    plain = build_saliency_model("light")
    plain.load_state_dict(model.state_dict())
    fast = AttentionObserver(model, channels_last=True)
    slow = AttentionObserver(plain, channels_last=False)
    assert fast.model.int_conv.weight.is_contiguous(memory_format=torch.channels_last)
    frames = np.random.default_rng(0).integers(0, 256, (3, 48, 112, 3), dtype=np.uint8)
    (maps_fast, feats_fast), (maps_slow, feats_slow) = fast.bottom_up(frames), slow.bottom_up(frames)
    assert maps_fast.is_contiguous() and feats_fast.is_contiguous()  # what the cache stores and reductions read
    torch.testing.assert_close(maps_fast, maps_slow, atol=1e-3, rtol=0)
    torch.testing.assert_close(feats_fast, feats_slow, atol=1e-3, rtol=1e-3)
    assert fast.fingerprint != slow.fingerprint  # maps of one layout are never served to the other


def test_a_damaged_disk_cache_entry_is_recomputed_and_rewritten(tmp_path, caplog):
    import logging

    from drive.vision.attention import BottomUpCache

    cache = BottomUpCache(memory_mb=0, directory=tmp_path)
    value = (torch.ones(2, 1, 3, 4), torch.zeros(2, 5, 3, 4))
    cache.put("clip", value)
    (tmp_path / "clip.pt").write_bytes(b"cut short")
    with caplog.at_level(logging.WARNING, logger="drive.vision"):
        assert cache.get("clip") is None  # a miss: the caller recomputes
    assert "clip.pt is unreadable" in caplog.text and "recomputing and rewriting" in caplog.text
    cache.put("clip", value)
    again = BottomUpCache(memory_mb=0, directory=tmp_path).get("clip")
    assert again is not None and torch.equal(again[0], value[0])
