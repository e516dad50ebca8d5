"""The reference's pyramid filters and weights (spec section 3, TorchFovea), checked against a NumPy transcription
of the spec's formulas, and the project's default foveation checked against output saved before the switch.

The NumPy code below is written from the spec alone, loop by loop, in float64:

* the 5x5 kernel is the outer product of [1, 4, 6, 4, 1] / 16, applied with 2-pixel reflect padding;
* down-sampling is that blur followed by bilinear resampling by 0.5 with align_corners=False, i.e. output pixel k
  reads the blurred signal at 2k + 0.5 (the mean of samples 2k and 2k + 1), giving floor(n / 2) pixels;
* up-sampling is bilinear resampling to 2n with align_corners=True (output j reads input j (n - 1) / (2n - 1)),
  then the blur, with no zero insertion and no gain, then a nearest resize where the finer level is odd;
* bands L_i = cur - up(down(cur)); reconstruction F = up(down) of the coarsest band, then F = up(F) + L_i G_i;
* weights: either the analytic Gaussian at the centres of the 2**i blocks each level pixel averages, or the
  reference's filter bank (a (2H-1)x(2W-1) Gaussian, down-sampled per level) cropped at
  trunc(size / 2 - fixation / 2**i).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from drive.vision.foveation import (
    Foveator,
    foveate,
    foveate_per_sample,
    reference_band_weights,
    reference_filter_bank,
    reference_pyr_down,
    reference_pyr_up,
)

from ..tolerance import assert_close_to_scale

FIXTURE = Path(__file__).parent / "data" / "foveation_default.npz"

# ------------------------------------------------------------------------------------------------ NumPy transcription

KERNEL = np.outer([1, 4, 6, 4, 1], [1, 4, 6, 4, 1]) / 256.0


def np_blur(x: np.ndarray) -> np.ndarray:
    """(C, H, W): 5x5 kernel, reflect padding of 2 (the edge pixel itself is not repeated)."""
    padded = np.pad(x, ((0, 0), (2, 2), (2, 2)), mode="reflect")
    out = np.zeros_like(x)
    height, width = x.shape[1:]
    for dy in range(5):
        for dx in range(5):
            out += KERNEL[dy, dx] * padded[:, dy:dy + height, dx:dx + width]
    return out


def np_down(x: np.ndarray) -> np.ndarray:
    blurred = np_blur(x)
    h, w = blurred.shape[1] // 2, blurred.shape[2] // 2
    out = np.zeros((x.shape[0], h, w))
    for r in range(h):
        for c in range(w):
            out[:, r, c] = blurred[:, 2 * r:2 * r + 2, 2 * c:2 * c + 2].mean(axis=(1, 2))
    return out


def np_linear_align_corners(x: np.ndarray, axis: int, size: int) -> np.ndarray:
    n = x.shape[axis]
    out = []
    for j in range(size):
        pos = j * (n - 1) / (size - 1)
        lo = min(int(np.floor(pos)), n - 1)
        hi = min(lo + 1, n - 1)
        frac = pos - lo
        out.append((1 - frac) * np.take(x, lo, axis) + frac * np.take(x, hi, axis))
    return np.stack(out, axis=axis)


def np_nearest(x: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    height, width = x.shape[1:]
    rows = [int(np.floor(r * height / size[0])) for r in range(size[0])]
    cols = [int(np.floor(c * width / size[1])) for c in range(size[1])]
    return x[:, rows][:, :, cols]


def np_up(x: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    h, w = x.shape[1:]
    up = np_blur(np_linear_align_corners(np_linear_align_corners(x, 1, 2 * h), 2, 2 * w))
    return up if up.shape[1:] == tuple(size) else np_nearest(up, size)


def np_analytic_weight(level: int, h: int, w: int, fx: float, fy: float, sigma: float) -> np.ndarray:
    scale = 2**level
    centre = (scale - 1) / 2  # a level pixel averages a scale x scale block of full-resolution pixels
    out = np.zeros((h, w))
    for r in range(h):
        for c in range(w):
            dx, dy = c * scale + centre - fx, r * scale + centre - fy
            out[r, c] = np.exp(-(dx**2 + dy**2) / (2 * sigma**2))
    return out


def np_filter_bank(height: int, width: int, sigma: float, levels: int) -> list[np.ndarray]:
    m, n = 2 * height, 2 * width
    xc, yc = round(n / 2), round(m / 2)
    xs, ys = np.arange(-xc, n - xc - 1), np.arange(-yc, m - yc - 1)  # both one short (B16)
    base = np.exp(-(xs[None, :] ** 2 + ys[:, None] ** 2) / (2 * sigma**2))
    bank = [base / base.max()]
    for _ in range(levels - 1):
        bank.append(np_down(bank[-1][None])[0])
    return bank


def np_foveate(image: np.ndarray, fx: float, fy: float, levels: int, weights: str = "analytic") -> np.ndarray:
    """(C, H, W) float64 image, fixation (x, y) in pixels, sigma min(H, W) / 6."""
    sigma = min(image.shape[1:]) / 6
    bands, cur = [], image
    for _ in range(levels):
        down = np_down(cur)
        up = np_up(down, cur.shape[1:])
        bands.append(cur - up)
        cur = down
    result = up  # the low-pass: up(down(.)) of the coarsest band, at that band's size
    bank = np_filter_bank(*image.shape[1:], sigma, levels) if weights == "reference" else None
    for i in reversed(range(levels)):
        h, w = bands[i].shape[1:]
        if bank is None:
            weight = np_analytic_weight(i, h, w, fx, fy, sigma)
        else:
            rows, cols = bank[i].shape
            left, top = int(cols / 2 - fx / 2**i), int(rows / 2 - fy / 2**i)
            weight = bank[i][top:top + h, left:left + w]
            assert weight.shape == (h, w)
        if i < levels - 1:
            result = np_up(result, (h, w))
        result = result + bands[i] * weight
    return result


def noise(channels: int, height: int, width: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).random((channels, height, width))


def run(image: np.ndarray, fixations, levels: int, filters="reference", weights="analytic", dtype=torch.float64):
    images = torch.tensor(np.stack([image] * len(fixations)), dtype=dtype)
    fix = torch.tensor(fixations, dtype=dtype)
    return Foveator(levels=levels, filters=filters, weights=weights)(images, fix).double().numpy()


# ------------------------------------------------------------------------------------------------ reference filters


@pytest.mark.parametrize(("size", "levels"), [((40, 56), 3), ((37, 53), 3), ((32, 48), 5)])
def test_reference_filters_match_the_spec_formulas(size, levels):
    image = noise(3, *size, seed=1)
    fixations = [(10.3, 7.8), (0.0, size[0] - 1.0), (size[1] - 1.0, 0.0)]
    out = run(image, fixations, levels)
    for k, (fx, fy) in enumerate(fixations):
        np.testing.assert_allclose(out[k], np_foveate(image, fx, fy, levels), rtol=0, atol=1e-12)


def test_reference_operators_match_the_spec_formulas():
    image = noise(2, 11, 14, seed=2)
    taps = torch.tensor([1.0, 4.0, 6.0, 4.0, 1.0], dtype=torch.float64) / 16
    down = reference_pyr_down(torch.tensor(image[None]), taps)[0].numpy()
    assert down.shape == (2, 5, 7)  # floor(11 / 2), floor(14 / 2)
    np.testing.assert_allclose(down, np_down(image), atol=1e-14)
    up = reference_pyr_up(torch.tensor(down[None]), (11, 14), taps)[0].numpy()
    np.testing.assert_allclose(up, np_up(down, (11, 14)), atol=1e-14)


def test_reference_sampling_by_hand():
    taps = torch.tensor([1.0, 4.0, 6.0, 4.0, 1.0], dtype=torch.float64) / 16
    # Up: a ramp [0, 1] along the rows goes bilinearly (aligned corners) to [0, 1/3, 2/3, 1]; reflect-padded,
    # [2/3, 1/3 | 0, 1/3, 2/3, 1 | 2/3, 1/3], and blurred: (2/3 + 4/3 + 0 + 4/3 + 2/3) / 16 = 4/16, then
    # (1/3 + 0 + 2 + 8/3 + 1) / 16 = 6/16, (0 + 4/3 + 4 + 4 + 2/3) / 16 = 10/16, (1/3 + 8/3 + 6 + 8/3 + 1/3) / 16
    # = 12/16. Both rows are equal, so the vertical blur changes nothing. No gain: the mean stays 1/2.
    ramp = torch.tensor([[[[0.0, 1.0], [0.0, 1.0]]]], dtype=torch.float64)
    up = reference_pyr_up(ramp, (4, 4), taps)[0, 0].numpy()
    np.testing.assert_allclose(up, np.tile([0.25, 0.375, 0.625, 0.75], (4, 1)), atol=1e-15)
    # Down: a column ramp 0..5 is linear, so the blur keeps it inside and reflect padding bends it at the ends:
    # column 0 reads [2, 1, 0, 1, 2] -> (2 + 4 + 0 + 4 + 2) / 16 = 12/16, column 1 [1, 0, 1, 2, 3] ->
    # (1 + 0 + 6 + 8 + 3) / 16 = 18/16; columns 2, 3 stay 2, 3; column 4 reads [2, 3, 4, 5, 4] -> 62/16 and
    # column 5 [3, 4, 5, 4, 3] -> 68/16. The means of the pairs are 30/32, 2.5 and 130/32.
    columns = torch.arange(6, dtype=torch.float64).expand(1, 1, 4, 6)
    down = reference_pyr_down(columns, taps)[0, 0].numpy()
    np.testing.assert_allclose(down, np.tile([30 / 32, 2.5, 130 / 32], (2, 1)), atol=1e-15)


def test_reference_filters_reconstruct_exactly_with_unit_weights():
    for size in [(64, 96), (37, 53)]:
        images = torch.tensor(noise(3, *size, seed=3)[None])
        out = foveate(images, torch.tensor([[5.0, 6.0]], dtype=torch.float64), levels=5, weights_one=True,
                      filters="reference")
        np.testing.assert_allclose(out.numpy(), images.numpy(), atol=1e-12)


def test_both_filter_sets_commute_with_standardisation():
    images = torch.tensor(noise(3, 48, 64, seed=4)[None])
    fix = torch.tensor([[20.5, 30.25]], dtype=torch.float64)
    mean = torch.tensor([0.218, 0.220, 0.209], dtype=torch.float64).view(1, 3, 1, 1)
    std = torch.tensor([0.277, 0.280, 0.277], dtype=torch.float64).view(1, 3, 1, 1)
    for filters, weights in [("project", "analytic"), ("reference", "analytic"), ("reference", "reference")]:
        model = Foveator(filters=filters, weights=weights)
        np.testing.assert_allclose(model((images - mean) / std, fix).numpy(),
                                   ((model(images, fix) - mean) / std).numpy(), atol=1e-12)


# ------------------------------------------------------------------------------------------------ reference weights


def test_reference_filter_bank_sizes_and_peak_at_480x640():
    bank = reference_filter_bank(480, 640, 80.0, 5)
    assert [tuple(level.shape) for level in bank] == [(959, 1279), (479, 639), (239, 319), (119, 159), (59, 79)]
    assert bank[0].max() == 1.0 and bank[0][480, 640] == 1.0


def test_reference_weights_peak_where_the_truncated_crop_puts_them():
    # Level 0 at 480x640, fixation (320, 240): the crop starts at column int(1279/2 - 320) = 319 and row
    # int(959/2 - 240) = 239, so the bank's peak (column 640, row 480) lands on pixel (321, 241).
    bank = reference_filter_bank(480, 640, 80.0, 5, dtype=torch.float32)
    sizes = [(480 // 2**i, 640 // 2**i) for i in range(5)]
    weights = reference_band_weights(torch.tensor([[320.0, 240.0], [320.6, 240.0]]), sizes, bank)
    assert [tuple(w.shape) for w in weights] == [(2, 1, h, w) for h, w in sizes]
    peak = divmod(int(weights[0][0, 0].argmax()), 640)
    assert peak == (241, 321) and weights[0][0, 0, 241, 321] == 1.0
    # 320.6: int(639.5 - 320.6) = int(318.9) = 318, so the peak moves to column 322.
    assert divmod(int(weights[0][1, 0].argmax()), 640) == (241, 322)


@pytest.mark.parametrize("size", [(64, 96), (40, 70)])
def test_reference_filters_and_weights_are_torchfovea(size):
    image = noise(3, *size, seed=5)
    height, width = size
    fixations = [(0.0, 0.0), (width - 1.0, height - 1.0), (31.7, 20.2), (47.5, 10.5)]
    out = run(image, fixations, 5, weights="reference")
    for k, (fx, fy) in enumerate(fixations):
        np.testing.assert_allclose(out[k], np_foveate(image, fx, fy, 5, weights="reference"), rtol=0, atol=1e-12)
    batched = torch.tensor(np.stack([image] * 4))
    fix = torch.tensor(fixations, dtype=torch.float64)
    np.testing.assert_allclose(foveate_per_sample(batched, fix, filters="reference", weights="reference").numpy(),
                               out, atol=1e-12)


def test_reference_weights_with_the_project_filters():
    # The options are independent: the bank crops fit the project's (ceil-sized) levels too.
    images = torch.tensor(noise(3, 37, 53, seed=6)[None], dtype=torch.float32)
    out = foveate(images, torch.tensor([[52.0, 36.0]]), weights="reference")
    assert out.shape == images.shape and torch.isfinite(out).all()


# ------------------------------------------------------------------------------------------------ the switch


def relative_difference(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


def test_the_filter_switch_changes_the_output():
    image = noise(3, 96, 128, seed=7)
    fixations = [(60.3, 41.7)]
    project = run(image, fixations, 5, filters="project", dtype=torch.float32)
    reference = run(image, fixations, 5, filters="reference", dtype=torch.float32)
    full = run(image, fixations, 5, filters="reference", weights="reference", dtype=torch.float32)
    # Measured on this noise: 0.5% between the filter sets, 4% more from the reference weights.
    assert relative_difference(project, reference) > 1e-3
    assert relative_difference(reference, full) > 1e-2


def test_default_foveation_is_unchanged():
    # written by the code before the switch existed (2 samples, 24x40, 5 levels), on another machine: exp and the
    # fused multiply-adds may round differently on another CPU, so the bound is float32 rounding on the scale
    saved = np.load(FIXTURE)
    images, fix = torch.from_numpy(saved["images"]), torch.from_numpy(saved["fixations"])
    for model in (Foveator(), Foveator(filters="project", weights="analytic")):
        assert_close_to_scale(model(images, fix).numpy(), saved["output"], 1e-6, "foveation")
    assert_close_to_scale(foveate(images, fix).numpy(), saved["output"], 1e-6, "foveate")


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_reference_mode_on_cuda_agrees_with_cpu():
    images = torch.rand(3, 3, 96, 128, generator=torch.Generator().manual_seed(8))
    fix = torch.tensor([[0.0, 0.0], [127.0, 95.0], [60.3, 41.7]])
    model = Foveator(filters="reference", weights="reference")
    on_gpu = model.to("cuda")(images.cuda(), fix.cuda())
    assert on_gpu.device.type == "cuda"
    torch.testing.assert_close(on_gpu.cpu(), Foveator(filters="reference", weights="reference")(images, fix),
                               atol=1e-5, rtol=0)


def test_bad_options_raise():
    with pytest.raises(ValueError, match="filters must be one of"):
        Foveator(filters="kornia")
    with pytest.raises(ValueError, match="weights must be one of"):
        Foveator(weights="bank")
    with pytest.raises(ValueError, match="H, W >= 32"):
        foveate(torch.rand(1, 3, 24, 40), torch.tensor([[1.0, 1.0]]), filters="reference")
    with pytest.raises(ValueError, match="cannot upsample"):
        reference_pyr_up(torch.rand(1, 1, 4, 4), (10, 8), torch.ones(5) / 5)
