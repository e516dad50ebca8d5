"""Foveation (spec section 3): exact pyramid, detail kept at the fixation only, peak placement, batching, dtypes,
devices and bad inputs.

The thresholds below were measured on seeded noise / checkerboard images and carry a wide margin; each comment says
what was measured.
"""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from drive.vision import Foveator, foveate
from drive.vision.foveation import (
    band_weights,
    binomial_taps,
    blur,
    default_sigma,
    foveate_per_sample,
    level_sizes,
    pyr_up,
)

H, W = 64, 96  # non-square on purpose, so a swapped (x, y) cannot pass


def noise(batch: int, height: int = H, width: int = W, seed: int = 0, dtype: torch.dtype = torch.float32):
    gen = torch.Generator().manual_seed(seed)
    return torch.rand(batch, 3, height, width, generator=gen, dtype=dtype)


def checkerboard(height: int, width: int) -> torch.Tensor:
    """(1, 3, H, W) one-pixel checkerboard: all of its energy is at the highest frequency."""
    board = (torch.arange(height)[:, None] + torch.arange(width)[None, :]) % 2
    return board.float().expand(1, 3, height, width).clone()


def fixation(x: float, y: float, batch: int = 1) -> torch.Tensor:
    return torch.tensor([[x, y]]).expand(batch, 2).clone()


def high_freq(images: torch.Tensor) -> torch.Tensor:
    """(B, C, H, W) -> (B, H, W) local high-frequency energy |x - box3(x)|, averaged over channels.

    A 3x3 box blur, deliberately not the module's binomial blur, so the measure is independent of the code tested.
    """
    smooth = F.avg_pool2d(images, 3, stride=1, padding=1, count_include_pad=False)
    return (images - smooth).abs().mean(1)


# ------------------------------------------------------------------------------------------------ reconstruction


@pytest.mark.parametrize("size", [(64, 96), (37, 53)])
@pytest.mark.parametrize("levels", [1, 2, 3, 4, 5])
def test_unit_weights_reconstruct_input_exactly(size: tuple[int, int], levels: int) -> None:
    images = noise(2, *size)
    fix = torch.tensor([[3.0, 5.0], [size[1] - 1.0, 0.0]])
    out = foveate(images, fix, levels=levels, weights_one=True)
    assert out.shape == images.shape
    torch.testing.assert_close(out, images, atol=1e-5, rtol=0)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_pyr_up_is_the_zero_filled_blur_bit_for_bit(dtype: torch.dtype) -> None:
    """pyr_up filters per phase; its definition is zero insertion, the 5x5 binomial blur (reflect) and x4."""
    taps = binomial_taps(dtype)
    for h, w in [(2, 3), (3, 2), (4, 5), (5, 8), (7, 7), (15, 36)]:
        coarse = noise(2, h, w, dtype=dtype)
        for size in [(2 * h - 1, 2 * w - 1), (2 * h - 1, 2 * w), (2 * h, 2 * w - 1), (2 * h, 2 * w)]:
            sparse = coarse.new_zeros(2, 3, *size)
            sparse[..., ::2, ::2] = coarse
            expected = blur(sparse, taps) * 4.0
            assert torch.equal(pyr_up(coarse, size, taps), expected), (h, w, size)


def test_huge_sigma_is_almost_identity() -> None:
    # Through the weighted path: every G_i is ~1 when sigma dwarfs the image (measured max error 1e-7).
    images = noise(2)
    out = foveate(images, fixation(10.0, 50.0, 2), sigma=1e6)
    torch.testing.assert_close(out, images, atol=1e-5, rtol=0)


def test_default_sigma_blurs_the_input() -> None:
    # Guards the tests above against a foveate that returns its input untouched (measured mean error 0.2).
    images = noise(1)
    assert (foveate(images, fixation(48.0, 32.0)) - images).abs().mean() > 0.1


# ------------------------------------------------------------------------------------------------ foveation effect


@pytest.mark.parametrize("pattern", ["noise", "checkerboard"])
def test_detail_kept_at_fixation_and_lost_in_far_corner(pattern: str) -> None:
    height, width = 120, 160  # sigma = 20 px
    images = noise(1, height, width) if pattern == "noise" else checkerboard(height, width)
    fx, fy = 40, 30
    out = foveate(images, fixation(float(fx), float(fy)))
    before, after = high_freq(images)[0], high_freq(out)[0]

    window = (slice(fy - 4, fy + 5), slice(fx - 4, fx + 5))  # 9x9 around the fixation
    kept = after[window].mean() / before[window].mean()
    corner = (slice(height - 9, height), slice(width - 9, width))  # ~145 px = 7 sigma away
    left = after[corner].mean() / before[corner].mean()
    # Measured: kept 0.98 for both patterns; left < 3e-5 for both.
    assert kept > 0.9, f"fixated window kept only {kept:.3f} of its high-frequency energy"
    assert left < 0.01, f"far corner still has {left:.4f} of its high-frequency energy"


# ------------------------------------------------------------------------------------------------ peak placement

PEAKS = [
    (48.0, 32.0),  # centre
    (0.0, 0.0),
    (W - 1.0, H - 1.0),
    (0.4, 31.0),  # left border
    (W - 1.4, 20.0),  # right border
    (50.0, 0.3),  # top border
    (20.0, H - 1.3),  # bottom border
    (33.4, 17.6),  # fractional, interior
]


@pytest.mark.parametrize("fix", PEAKS)
def test_level0_weight_peaks_on_fixation_pixel(fix: tuple[float, float]) -> None:
    weights = band_weights(fixation(*fix), level_sizes(H, W, 5), default_sigma(H, W))
    assert [tuple(w.shape) for w in weights] == [(1, 1, h, w) for h, w in level_sizes(H, W, 5)]
    row, col = divmod(int(weights[0].argmax()), W)
    assert (col, row) == (round(fix[0]), round(fix[1]))
    assert weights[0].max() <= 1.0
    if fix[0].is_integer() and fix[1].is_integer():
        assert weights[0].max() == 1.0


def test_coarse_weights_peak_at_scaled_fixation() -> None:
    # Level-i pixel u sits at full-resolution u * 2**i, so the peak is at round(fixation / 2**i).
    x, y = 33.4, 17.6
    weights = band_weights(fixation(x, y), level_sizes(H, W, 5), default_sigma(H, W))
    for i, weight in enumerate(weights):
        row, col = divmod(int(weight.argmax()), weight.shape[-1])
        assert (col, row) == (round(x / 2**i), round(y / 2**i)), f"level {i}"


@pytest.mark.parametrize("fix", PEAKS)
def test_error_is_smallest_at_fixation(fix: tuple[float, float]) -> None:
    # Averaged over 16 noise images so that chance agreement of one far pixel with the low-pass cannot win.
    images = noise(16, seed=1)
    error = (foveate(images, fixation(*fix, 16)) - images).abs().mean((0, 1))
    row, col = divmod(int(error.argmin()), W)
    # Measured: argmin within 1 px of the rounded fixation; error there <= 0.035 of the median error.
    assert abs(col - round(fix[0])) <= 2 and abs(row - round(fix[1])) <= 2, f"argmin at {(col, row)}"
    assert error[round(fix[1]), round(fix[0])] < 0.1 * error.median()


def test_fixations_outside_are_clamped_to_the_image() -> None:
    images = noise(2)
    outside = torch.tensor([[-30.0, 500.0], [float("inf"), -2.0]])
    inside = torch.tensor([[0.0, H - 1.0], [W - 1.0, 0.0]])
    torch.testing.assert_close(foveate(images, outside), foveate(images, inside), atol=0, rtol=0)


# ------------------------------------------------------------------------------------------------ batching


def random_fixations(batch: int, seed: int) -> torch.Tensor:
    gen = torch.Generator().manual_seed(seed)
    return torch.rand(batch, 2, generator=gen) * torch.tensor([W - 1.0, H - 1.0])


def test_batched_equals_per_sample_loop() -> None:
    images, fix = noise(4), random_fixations(4, seed=2)
    torch.testing.assert_close(foveate(images, fix), foveate_per_sample(images, fix), atol=1e-5, rtol=0)


def test_sample_does_not_depend_on_the_others() -> None:
    images, fix = noise(4), random_fixations(4, seed=3)
    other_images, other_fix = noise(4, seed=9), random_fixations(4, seed=4)
    other_images[1], other_fix[1] = images[1], fix[1]
    first, second = foveate(images, fix), foveate(other_images, other_fix)
    torch.testing.assert_close(first[1], second[1], atol=1e-6, rtol=0)
    assert not torch.allclose(first[0], second[0], atol=1e-3)


# ------------------------------------------------------------------------------------------------ dtypes, devices


def test_float64_in_float64_out() -> None:
    images, fix = noise(2, dtype=torch.float64), random_fixations(2, seed=5)
    out = foveate(images, fix)
    assert out.dtype == torch.float64
    torch.testing.assert_close(out.float(), foveate(images.float(), fix), atol=1e-5, rtol=0)


def test_taps_are_a_non_persistent_buffer() -> None:
    model = Foveator(sigma=12.0, levels=3).to(torch.float64)
    assert model.taps.dtype == torch.float64
    assert "taps" in dict(model.named_buffers())
    assert model.state_dict() == {}


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cpu_and_cuda_agree() -> None:
    images, fix = noise(4), random_fixations(4, seed=6)
    model = Foveator()
    on_gpu = model.to("cuda")(images.cuda(), fix.cuda())
    assert on_gpu.device.type == "cuda"
    torch.testing.assert_close(on_gpu.cpu(), foveate(images, fix), atol=1e-5, rtol=0)


# ------------------------------------------------------------------------------------------------ bad inputs

BAD_INPUTS = [
    ("image ndim 3", lambda: foveate(noise(1)[0], fixation(1.0, 1.0)), r"images must have shape \(B, C, H, W\)"),
    ("integer image", lambda: foveate(torch.zeros(1, 3, 8, 8, dtype=torch.uint8), fixation(1.0, 1.0)), "floating"),
    ("fixations (B, 3)", lambda: foveate(noise(2), torch.zeros(2, 3)), r"fixations must have shape \(B, 2\)"),
    ("fixations 1-D", lambda: foveate(noise(1), torch.zeros(2)), r"fixations must have shape \(B, 2\)"),
    ("batch mismatch", lambda: foveate(noise(2), torch.zeros(3, 2)), r"shape \(B, 2\) with B = 2"),
    ("NaN fixation", lambda: foveate(noise(2), torch.tensor([[1.0, 2.0], [float("nan"), 3.0]])), "NaN"),
    ("NaN per sample", lambda: foveate_per_sample(noise(1), torch.tensor([[float("nan"), 3.0]])), "NaN"),
    ("levels 0", lambda: foveate(noise(1), fixation(1.0, 1.0), levels=0), "levels must be >= 1"),
    ("sigma 0", lambda: foveate(noise(1), fixation(1.0, 1.0), sigma=0.0), "sigma must be a positive"),
]


@pytest.mark.parametrize(("case", "call", "message"), BAD_INPUTS, ids=[case[0] for case in BAD_INPUTS])
def test_bad_inputs_raise(case: str, call, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        call()
