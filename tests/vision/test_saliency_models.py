"""Saliency networks (MLNet, LightSaliency), their factory and losses: shapes, layout, weights, learning."""

from __future__ import annotations

import socket

import pytest
import torch
from torch import nn

from drive.vision.saliency import (
    SALIENCY_MODELS,
    LightSaliency,
    MLNet,
    VGGWeightsError,
    build_saliency_model,
    count_conv_macs,
    kld_cc_loss,
    mlnet_loss,
)
from drive.vision.saliency.mlnet import apply_prior, init_prior_

TORCHVISION_CONV_INDICES = [0, 2, 5, 7, 10, 12, 14, 17, 19, 21, 24, 26, 28]


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    """Run single-threaded: these tensors are small, so intra-op threads only add synchronisation, and when other
    jobs share the cores an OpenMP barrier can cost ~0.4 s per op (a 300x slowdown measured on 2 cores)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def mlnet() -> MLNet:
    torch.manual_seed(0)
    return MLNet().eval()


def blob(height: int, width: int, row: float, col: float, sigma: float = 1.0) -> torch.Tensor:
    """(1, 1, h, w) Gaussian bump with peak 1 at (row, col) pixels."""
    rows = torch.arange(height, dtype=torch.float32).view(-1, 1)
    cols = torch.arange(width, dtype=torch.float32).view(1, -1)
    return torch.exp(-((rows - row) ** 2 + (cols - col) ** 2) / (2 * sigma**2)).view(1, 1, height, width)


def fake_vgg16_state_dict() -> dict[str, torch.Tensor]:
    """Random tensors under torchvision's vgg16 keys; the classifier is small since it is ignored anyway."""
    generator = torch.Generator().manual_seed(1)
    state, in_channels = {}, 3
    channels = [64, 64, 128, 128, 256, 256, 256, 512, 512, 512, 512, 512, 512]
    for index, out_channels in zip(TORCHVISION_CONV_INDICES, channels, strict=True):
        state[f"features.{index}.weight"] = torch.randn(out_channels, in_channels, 3, 3, generator=generator)
        state[f"features.{index}.bias"] = torch.randn(out_channels, generator=generator)
        in_channels = out_channels
    for index in (0, 3, 6):
        state[f"classifier.{index}.weight"] = torch.randn(4, 4, generator=generator)
        state[f"classifier.{index}.bias"] = torch.randn(4, generator=generator)
    return state


@pytest.fixture
def no_network(monkeypatch):
    """Any attempt to open a connection or use torch.hub's downloader fails the test."""

    def refuse(*args, **kwargs):
        raise AssertionError("the network must not be touched")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(torch.hub, "download_url_to_file", refuse)
    monkeypatch.setattr(torch.hub, "load_state_dict_from_url", refuse)


# --- MLNet -------------------------------------------------------------------------------------------------------


def test_mlnet_full_resolution_shapes_and_1280_channel_concatenation(mlnet):
    captured = {}
    handle = mlnet.dropout.register_forward_pre_hook(lambda module, inputs: captured.update(taps=inputs[0].shape))
    try:
        with torch.no_grad():
            saliency, bottom = mlnet(torch.rand(1, 3, 480, 640))
    finally:
        handle.remove()
    assert captured["taps"] == (1, 1280, 60, 80)
    assert saliency.shape == (1, 1, 60, 80)
    assert bottom.shape == (1, 64, 60, 80)
    assert (saliency >= 0).all()
    assert (mlnet.out_channels, mlnet.stride, mlnet.name) == (64, 8, "mlnet")


def test_mlnet_vgg_layout_matches_torchvision_indices(mlnet):
    features = mlnet.features
    assert len(features) == 30  # torchvision's 31 modules minus pool5
    assert [i for i, m in enumerate(features) if isinstance(m, nn.Conv2d)] == TORCHVISION_CONV_INDICES
    pool4 = features[23]
    assert isinstance(pool4, nn.MaxPool2d)
    assert (pool4.kernel_size, pool4.stride, pool4.padding) == (5, 1, 2)
    for index in (4, 9, 16):
        assert (features[index].kernel_size, features[index].stride) == (2, 2)
    assert isinstance(features[29], nn.ReLU)
    assert mlnet.multilevel_features(torch.rand(1, 3, 32, 48)).shape == (1, 1280, 4, 6)


@pytest.mark.parametrize("size", [(32, 32), (48, 112), (120, 288)])
def test_mlnet_output_follows_input_size(mlnet, size):
    with torch.no_grad():
        saliency, bottom = mlnet(torch.rand(2, 3, *size))
    assert saliency.shape == (2, 1, size[0] // 8, size[1] // 8)
    assert bottom.shape == (2, 64, size[0] // 8, size[1] // 8)


def test_mlnet_rejects_sizes_not_divisible_by_8_and_bad_channels(mlnet):
    with pytest.raises(ValueError, match="divisible by 8"):
        mlnet(torch.rand(1, 3, 36, 48))
    with pytest.raises(ValueError, match=r"\(B, 3, H, W\)"):
        mlnet(torch.rand(1, 1, 32, 32))


def test_mlnet_freezes_conv1_1_through_conv5_1(mlnet):
    # the reference counts the backbone's parameter tensors; the model's own "prior" (kept under the reference's
    # state-dict key) is listed before its children's by named_parameters, so it is left out of the count
    params = [(name, p) for name, p in mlnet.named_parameters() if name != "prior"]
    frozen = [name for name, p in mlnet.named_parameters() if not p.requires_grad]
    assert len(frozen) == 22
    assert frozen == [name for name, _ in params[:22]]
    assert frozen == [f"features.{name}" for name, _ in list(mlnet.features.named_parameters())[:22]]
    assert frozen[0] == "features.0.weight" and frozen[-1] == "features.24.bias"  # conv1_1 .. conv5_1
    assert all(p.requires_grad for _, p in params[22:]) and mlnet.prior.requires_grad  # conv5_2, conv5_3, head
    assert all(p.requires_grad for p in MLNet(freeze_through=None).parameters())
    with pytest.raises(ValueError, match="freeze_through"):
        MLNet(freeze_through="conv9_9")


def test_mlnet_gradients_reach_only_the_trainable_parameters():
    model = MLNet(dropout=0.0)
    saliency, _ = model(torch.rand(1, 3, 32, 48))
    mlnet_loss(saliency, blob(4, 6, 2, 3), prior=model.prior).backward()
    for name, param in model.named_parameters():
        if param.requires_grad:
            assert param.grad is not None and param.grad.abs().sum() > 0, name
        else:
            assert param.grad is None, name


def test_mlnet_prior_init_modes():
    assert torch.equal(MLNet(prior_init="ones").prior, torch.ones(1, 1, 6, 8))
    torch.manual_seed(0)
    reference = MLNet(prior_init="reference").prior
    assert reference.shape == (1, 1, 6, 8)
    assert not torch.equal(reference, torch.ones_like(reference))
    assert abs(reference.mean().item()) < 0.1 and 0.08 < reference.std().item() < 0.22
    # the reference draw over many seeds: xavier_normal_ with fan_in = fan_out = 48, std sqrt(2/96) = 0.1443
    draws = []
    for seed in range(300):
        torch.manual_seed(seed)
        draws.append(init_prior_(torch.empty(1, 1, 6, 8), "reference"))
    pooled = torch.cat(draws)
    assert abs(pooled.mean().item()) < 0.005
    assert abs(pooled.std().item() - (2 / 96) ** 0.5) < 0.004
    assert MLNet(prior_size=None).prior is None
    with pytest.raises(ValueError, match="prior_init"):
        MLNet(prior_init="zeros")


def test_prior_resize_equals_the_references_upsampling_bilinear_x10():
    prior = torch.rand(1, 1, 6, 8)
    expected = nn.UpsamplingBilinear2d(scale_factor=10)(prior)
    assert torch.allclose(apply_prior(torch.ones(1, 1, 60, 80), prior), expected, atol=1e-6)


# --- VGG-16 weights from disk ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def vgg_state() -> dict[str, torch.Tensor]:
    return fake_vgg16_state_dict()


@pytest.fixture(scope="module")
def loader() -> MLNet:
    """One model for the loading tests: every successful load overwrites all 26 conv tensors."""
    return MLNet()


@pytest.mark.parametrize("wrap", ["plain", "state_dict", "model", "module_prefix"])
def test_load_vgg16_weights_copies_every_conv(tmp_path, no_network, vgg_state, loader, wrap):
    state, model = vgg_state, loader
    with torch.no_grad():
        for param in model.features.parameters():
            param.fill_(float("nan"))  # a skipped copy would show as NaN
    saved = {
        "plain": state,
        "state_dict": {"state_dict": state, "epoch": 3},
        "model": {"model": state},
        "module_prefix": {f"module.{key}": value for key, value in state.items()},
    }[wrap]
    path = tmp_path / "vgg16.pth"
    torch.save(saved, path)
    loaded = model.load_vgg16_weights(path)
    assert len(loaded) == 26
    for index in TORCHVISION_CONV_INDICES:
        assert torch.equal(model.features[index].weight, state[f"features.{index}.weight"])
        assert torch.equal(model.features[index].bias, state[f"features.{index}.bias"])
    assert sum(not p.requires_grad for p in model.parameters()) == 22  # loading keeps the freezing


def test_from_vgg16_builds_and_loads(tmp_path, no_network, vgg_state):
    state = vgg_state
    torch.save(state, tmp_path / "vgg16.pth")
    model = MLNet.from_vgg16(tmp_path / "vgg16.pth", prior_size=None, freeze_through=None)
    assert torch.equal(model.features[28].weight, state["features.28.weight"])
    assert model.prior is None and all(p.requires_grad for p in model.parameters())


def test_load_vgg16_weights_names_the_file_and_the_bad_keys(tmp_path, no_network, vgg_state, loader):
    model = loader
    before = model.features[0].weight.clone()
    state = dict(vgg_state)
    del state["features.28.bias"]
    state["features.0.weight"] = torch.zeros(64, 3, 5, 5)
    path = tmp_path / "broken_vgg.pth"
    torch.save(state, path)
    with pytest.raises(VGGWeightsError, match="broken_vgg.pth") as info:
        model.load_vgg16_weights(path)
    assert "features.28.bias" in str(info.value)
    assert "features.0.weight (64, 3, 5, 5) != (64, 3, 3, 3)" in str(info.value)
    assert torch.equal(model.features[0].weight, before)  # nothing copied from a bad file
    with pytest.raises(VGGWeightsError, match="never downloaded"):
        model.load_vgg16_weights(tmp_path / "absent.pth")
    (tmp_path / "garbage.pth").write_bytes(b"not a checkpoint")
    with pytest.raises(VGGWeightsError, match="garbage.pth"):
        model.load_vgg16_weights(tmp_path / "garbage.pth")


# --- LightSaliency -----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("size", [(120, 288), (48, 112), (32, 32), (32, 48), (480, 640)])
def test_light_shapes(size):
    model = LightSaliency().eval()
    with torch.no_grad():
        saliency, bottom = model(torch.rand(1, 3, *size))
    assert saliency.shape == (1, 1, size[0] // 8, size[1] // 8)
    assert bottom.shape == (1, 64, size[0] // 8, size[1] // 8)
    assert (saliency >= 0).all()
    assert (model.out_channels, model.stride, model.name) == (64, 8, "light")


@pytest.mark.parametrize(
    "kwargs", [{"out_channels": 32}, {"prior_size": None}, {"norm": "batch", "width": 8}, {"width": 12}]
)
def test_light_options(kwargs):
    model = LightSaliency(**kwargs)
    saliency, bottom = model(torch.rand(2, 3, 48, 112))
    assert saliency.shape == (2, 1, 6, 14) and bottom.shape == (2, model.out_channels, 6, 14)


def test_count_conv_macs_on_a_single_conv():
    conv = nn.Conv2d(3, 4, 3, padding=1)
    assert count_conv_macs(nn.Sequential(conv), (8, 8)) == 8 * 8 * 4 * 3 * 3 * 3


def test_light_is_small_and_cheap():
    model = LightSaliency()
    params = sum(p.numel() for p in model.parameters())
    macs = count_conv_macs(model, (120, 288))
    # measured: 199,297 parameters, 0.133 G multiply-adds (0.27 GFLOP) per 120x288 frame
    assert params < 500_000, f"{params} parameters"
    assert 2 * macs < 1e9, f"{2 * macs / 1e9:.3f} GFLOP per 120x288 frame"


def test_light_gradients_reach_every_parameter():
    torch.manual_seed(0)
    model = LightSaliency()
    saliency, _ = model(torch.rand(2, 3, 32, 48))
    mlnet_loss(saliency, blob(4, 6, 1, 4).expand(2, 1, 4, 6), prior=model.prior).backward()
    for name, param in model.named_parameters():
        assert param.requires_grad, name
        assert param.grad is not None and param.grad.abs().sum() > 0, name


# --- both models: determinism, device moves, factory -------------------------------------------------------------


@pytest.mark.parametrize("name", ["mlnet", "light"])
def test_eval_mode_is_deterministic_and_buffers_follow_to(name):
    torch.manual_seed(0)
    model = build_saliency_model(name).eval()
    assert model.name == name and isinstance(model, SALIENCY_MODELS[name])
    images = torch.rand(2, 3, 32, 48)
    with torch.no_grad():
        first, second = model(images), model(images.clone())
    assert torch.equal(first[0], second[0]) and torch.equal(first[1], second[1])
    model.to(torch.float64)
    assert model.mean.dtype == model.std.dtype == torch.float64
    with torch.no_grad():
        saliency, _ = model(images.double())
    assert torch.allclose(saliency.float(), first[0], atol=1e-4, rtol=1e-4)
    model.to("meta")
    assert model.mean.device.type == model.std.device.type == "meta"
    assert "mean" not in model.state_dict()  # constants, not learned state


def test_mlnet_dropout_is_active_in_train_mode_only():
    torch.manual_seed(0)
    model = MLNet(dropout=0.5).train()
    images = torch.rand(1, 3, 32, 48)
    with torch.no_grad():
        assert not torch.equal(model(images)[1], model(images)[1])


def test_factory_rejects_unknown_names():
    with pytest.raises(ValueError, match=r"'nope'.*\['light', 'mlnet'\]"):
        build_saliency_model("nope")
    assert build_saliency_model("light", width=8, out_channels=16).out_channels == 16


# --- losses ------------------------------------------------------------------------------------------------------


def test_mlnet_loss_is_zero_for_a_perfect_prediction():
    target = blob(6, 8, 2, 5)  # max 1
    for pred in (target.clone(), 3.0 * target):  # only the shape counts: the prediction is divided by its max
        loss = mlnet_loss(pred, target, prior=torch.ones(1, 1, 6, 8))
        assert loss.item() == pytest.approx(0.0, abs=1e-10)


def test_mlnet_loss_hand_computed():
    pred = torch.tensor([[[[0.0, 1.0], [2.0, 4.0]]]])
    target = torch.tensor([[[[0.0, 0.5], [1.0, 0.5]]]])
    # o / max = (0, .25, .5, 1); minus y = (0, -.25, -.5, .5); over (1 - y + .1) = (1.1, .6, .1, .6)
    # -> (0, -0.41667, -5, 0.83333); squared (0, 0.173611, 25, 0.694444); mean 25.868056 / 4 = 6.467014
    assert mlnet_loss(pred, target).item() == pytest.approx(6.467014, rel=1e-5)
    assert mlnet_loss(pred, target[:, 0]).item() == pytest.approx(6.467014, rel=1e-5)  # (B, h, w) target
    prior = torch.full((1, 1, 6, 8), 0.5)  # sum (1 - p)^2 = 48 * 0.25 = 12
    assert mlnet_loss(pred, target, prior).item() == pytest.approx(6.467014 + 12 / 48, rel=1e-5)
    assert mlnet_loss(pred, target, prior, prior_divisor="reference").item() == pytest.approx(6.467014 + 12, rel=1e-5)
    assert mlnet_loss(pred, target, prior, prior_weight=2.0).item() == pytest.approx(6.467014 + 0.5, rel=1e-5)


def test_mlnet_loss_cells_divisor_is_a_48th_of_the_reference():
    pred, target, prior = torch.rand(2, 1, 6, 8), torch.rand(2, 1, 6, 8), torch.randn(1, 1, 6, 8)
    data = mlnet_loss(pred, target)
    cells = mlnet_loss(pred, target, prior, prior_divisor="cells") - data
    reference = mlnet_loss(pred, target, prior, prior_divisor="reference") - data
    assert cells.item() == pytest.approx(reference.item() / 48, rel=1e-4)
    with pytest.raises(ValueError, match="prior_divisor"):
        mlnet_loss(pred, target, prior, prior_divisor="pixels")


def test_kld_cc_loss_of_identical_maps_is_minus_cc_weight():
    target = blob(6, 8, 2, 5).expand(3, 1, 6, 8) + 0.01
    assert kld_cc_loss(target.clone(), target).item() == pytest.approx(-1.0, abs=1e-5)
    assert kld_cc_loss(5.0 * target, target, cc_weight=0.5).item() == pytest.approx(-0.5, abs=1e-5)


@pytest.mark.parametrize("loss_fn", [mlnet_loss, kld_cc_loss])
def test_losses_rank_a_better_prediction_lower(loss_fn):
    target = blob(12, 16, 5, 9, sigma=2.0)
    better, worse = blob(12, 16, 6, 8, sigma=2.0), blob(12, 16, 1, 1, sigma=2.0)
    assert loss_fn(better, target).item() < loss_fn(worse, target).item()


@pytest.mark.parametrize("loss_fn", [mlnet_loss, kld_cc_loss])
def test_losses_return_a_differentiable_scalar_and_check_shapes(loss_fn):
    pred = torch.rand(2, 1, 4, 6, requires_grad=True)
    loss = loss_fn(pred, torch.rand(2, 4, 6))
    assert loss.dim() == 0
    loss.backward()
    assert pred.grad is not None and torch.isfinite(pred.grad).all()
    with pytest.raises(ValueError, match=r"\(2, 1, 4, 6\).*\(2, 1, 5, 6\)"):
        loss_fn(pred, torch.rand(2, 1, 5, 6))


def test_kld_cc_loss_has_a_finite_gradient_for_a_dead_prediction():
    pred = torch.zeros(1, 1, 4, 6, requires_grad=True)
    loss = kld_cc_loss(pred, blob(4, 6, 1, 4))
    loss.backward()
    assert torch.isfinite(loss) and torch.isfinite(pred.grad).all()


# --- learning ----------------------------------------------------------------------------------------------------


def test_light_learns_a_fixed_blob():
    torch.manual_seed(0)
    model = LightSaliency()
    images = torch.rand(4, 3, 32, 48)
    target = blob(4, 6, 1, 4).expand(4, 1, 4, 6)
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-2)
    losses = []
    for _ in range(30):
        loss = kld_cc_loss(model(images)[0], target)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    with torch.no_grad():
        final = kld_cc_loss(model(images)[0], target).item()
    # kld_cc_loss >= -1 (KL >= 0, CC <= 1), so compare the shifted loss, which is >= 0.
    # Observed (seed 0, CPU): 13.387 at step 0 (the ReLU map is zero where the blob is, a large KL), -0.928 after
    # 10 steps, -0.941 after 30: the shifted loss falls from 14.39 to 0.059 (99.6%); seeds 1-3 give 91-99.8%.
    assert final + 1.0 <= 0.7 * (losses[0] + 1.0), (losses[0], final)
