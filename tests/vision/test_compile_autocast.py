"""The GPU switches of the saliency network: torch.compile with its fall-back to eager, bfloat16 autocast (CUDA
only, refused on the CPU), and channels-last memory."""

from __future__ import annotations

import logging

import numpy as np
import pytest
import torch

from drive.env import EnvConfig, make_observer
from drive.pretraining.saliency import check_saliency
from drive.runs.preflight import PreflightError
from drive.training.registry import check_train
from drive.vision.compiled import CompiledOrEager
from drive.vision.saliency import build_saliency_model


def model():
    torch.manual_seed(0)
    return build_saliency_model("light")


FRAMES = np.random.default_rng(0).integers(0, 256, (3, 48, 112, 3), dtype=np.uint8)


def test_a_network_that_fails_to_compile_runs_eager_with_a_warning(monkeypatch, caplog):
    def broken(module, **options):
        def call(*args, **kwargs):
            raise RuntimeError("no C++ compiler for inductor")
        return call

    monkeypatch.setattr(torch, "compile", broken)
    with caplog.at_level(logging.WARNING, logger="drive.vision"):
        observer = make_observer(model(), EnvConfig(compile=True, cache_memory_mb=0))
        maps, features = observer.bottom_up(FRAMES)
        again = observer.bottom_up(FRAMES)
    eager = make_observer(model(), EnvConfig(cache_memory_mb=0)).bottom_up(FRAMES)
    assert torch.equal(maps, eager[0]) and torch.equal(features, eager[1]) and torch.equal(again[0], maps)
    assert caplog.text.count("torch.compile of LightSaliency failed (RuntimeError: no C++ compiler") == 1
    assert not observer.network.is_compiled and observer.fingerprint.endswith("-compiled")

    def refused(module, **options):
        raise RuntimeError("compile unsupported here")

    monkeypatch.setattr(torch, "compile", refused)
    wrapped = CompiledOrEager(torch.nn.Identity())
    assert not wrapped.is_compiled and torch.equal(wrapped(torch.ones(2)), torch.ones(2))


def test_bfloat16_autocast_is_refused_on_the_cpu(tmp_path):
    with pytest.raises(ValueError, match="autocast_bf16 runs the network in bfloat16 on CUDA"):
        make_observer(model(), EnvConfig(autocast_bf16=True), "cpu")
    from drive.data import DataConfig
    from drive.pretraining.saliency import SaliencyTrainConfig
    from drive.training.env_learner import TrainConfig

    data = DataConfig(root=str(tmp_path / "absent"), synthetic_preset=None)  # reported with the rest
    train = TrainConfig(data=data, device="cpu")
    train.env.autocast_bf16 = True
    with pytest.raises(PreflightError, match="env.autocast_bf16=true runs the saliency network in bfloat16 on CUDA"):
        check_train(train)
    with pytest.raises(PreflightError, match="autocast_bf16=true runs"):
        check_saliency(SaliencyTrainConfig(data=data, device="cpu", autocast_bf16=True))


def test_the_env_network_runs_channels_last_by_default():
    observer = make_observer(model(), EnvConfig())
    assert observer.model.int_conv.weight.is_contiguous(memory_format=torch.channels_last)


@pytest.mark.gpu
def test_compiled_and_bfloat16_maps_match_float32_on_cuda():
    if not torch.cuda.is_available():
        pytest.skip("needs a CUDA device")
    plain = make_observer(model(), EnvConfig(cache_memory_mb=0), "cuda").bottom_up(FRAMES)
    half = make_observer(model(), EnvConfig(cache_memory_mb=0, autocast_bf16=True), "cuda")
    compiled = make_observer(model(), EnvConfig(cache_memory_mb=0, compile=True), "cuda")
    maps, features = half.bottom_up(FRAMES)
    assert maps.dtype == features.dtype == torch.float32
    torch.testing.assert_close(maps, plain[0], atol=5e-2, rtol=0)  # bfloat16 keeps ~3 significant digits
    cmaps, cfeatures = compiled.bottom_up(FRAMES)
    assert compiled.network.is_compiled  # compiled on a GPU, not fallen back
    torch.testing.assert_close(cmaps, plain[0], atol=1e-3, rtol=0)
    torch.testing.assert_close(cfeatures, plain[1], atol=1e-3, rtol=1e-3)
