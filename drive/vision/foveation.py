"""Foveation: keep full detail around a fixation point and let it fade with eccentricity (Geisler & Perry 1998).

The image is split into a Laplacian pyramid; band ``i`` (0 = finest) is multiplied by a Gaussian weight map ``G_i``
centred on the fixation, and the pyramid is collapsed again. Near the fixation every band survives (full detail),
far away only the low-pass residual does (a blurred periphery).

Conventions, used by every function here:

* images are ``(B, C, H, W)`` float tensors; fixations are ``(B, 2)`` float tensors of ``(x, y) = (column, row)``
  in pixels of the full-resolution input, pixel centres at integer coordinates;
* ``sigma`` is the Gaussian's standard deviation in full-resolution pixels; ``None`` means ``min(H, W) / 6``
  (80 px for the 480x640 env input, as in the reference);
* "down" is a 5x5 binomial blur (outer product of ``[1, 4, 6, 4, 1] / 16``, reflect padding) followed by keeping
  every second row and column starting at 0, so a side of ``n`` pixels becomes ``ceil(n / 2)``;
* "up" puts each coarse pixel back at its even position of the finer grid (zeros in between, the finer grid's
  exact size, so odd sizes need no crop) and applies the same blur times 4. Analysis and synthesis use this one
  operator, so with every weight equal to one the reconstruction is exact;
* level-``i`` pixel ``(u, v)`` (column, row) therefore sits at full-resolution ``(u * 2**i, v * 2**i)``: both
  operators are symmetric around the kept samples, so this is where its coefficient is centred.

Unlike the reference ``TorchFovea`` (spec section 3, bug B16) the weights are computed analytically for the actual
fixation: no precomputed (2H-1)x(2W-1) filter bank, no crops, no truncation of fractional fixations, no Python
loop over the batch.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor

__all__ = [
    "Foveator",
    "band_weights",
    "binomial_taps",
    "blur",
    "collapse",
    "default_sigma",
    "foveate",
    "foveate_per_sample",
    "laplacian_pyramid",
    "level_sizes",
    "pyr_down",
    "pyr_up",
]

_BINOMIAL = (1.0, 4.0, 6.0, 4.0, 1.0)


def binomial_taps(dtype: torch.dtype = torch.float32, device: torch.device | str | None = None) -> Tensor:
    """The 1-D binomial taps ``[1, 4, 6, 4, 1] / 16``, shape (5,); their outer product is the 5x5 blur."""
    return torch.tensor(_BINOMIAL, dtype=dtype, device=device) / 16.0


def default_sigma(height: int, width: int) -> float:
    """Default Gaussian width in full-resolution pixels: ``min(H, W) / 6``, as the reference env uses."""
    return min(height, width) / 6.0


# ------------------------------------------------------------------------------------------------ pyramid operators


def _blur_axis(x: Tensor, taps: Tensor, dim: int, stride: int) -> Tensor:
    """Blur (B, C, H, W) along ``dim`` (2 = rows, 3 = columns) with reflect padding, keeping every ``stride``-th."""
    n = x.shape[dim]
    # Reflection needs at least 3 samples for a 2-pixel pad; tiny coarse levels fall back to edge replication.
    mode = "reflect" if n > 2 else "replicate"
    padded = F.pad(x, (2, 2, 0, 0) if dim == 3 else (0, 0, 2, 2), mode=mode)
    span = stride * ((n - 1) // stride) + 1  # covers output samples 0, stride, ..., the last one <= n - 1
    # Five shifted multiply-adds: on CPU this is several times faster than a one-channel conv2d, and it never
    # computes the samples that the decimation would throw away.
    out = padded.narrow(dim, 0, span)[_every(dim, stride)] * taps[0]
    for k in range(1, 5):
        out = out.addcmul_(padded.narrow(dim, k, span)[_every(dim, stride)], taps[k])
    return out


def _every(dim: int, stride: int) -> tuple[slice, ...]:
    """Index that keeps every ``stride``-th element along ``dim`` of a 4-D tensor."""
    return (slice(None),) * dim + (slice(None, None, stride),)


def blur(images: Tensor, taps: Tensor, stride: int = 1) -> Tensor:
    """5x5 binomial blur of (B, C, H, W), separable, reflect padding; ``stride=2`` keeps rows/cols 0, 2, 4, ...

    ``taps`` are the 1-D taps (5,), see :func:`binomial_taps`; the 2-D kernel is their outer product.
    """
    return _blur_axis(_blur_axis(images, taps, 3, stride), taps, 2, stride)


def pyr_down(images: Tensor, taps: Tensor) -> Tensor:
    """(B, C, H, W) -> (B, C, ceil(H/2), ceil(W/2)): blur, then keep the even rows and columns."""
    return blur(images, taps, stride=2)


def pyr_up(images: Tensor, size: tuple[int, int], taps: Tensor) -> Tensor:
    """(B, C, h, w) -> (B, C, *size), ``size`` in {2h-1, 2h} x {2w-1, 2w}: zero insertion at even positions, blur x4.

    The factor 4 restores the mean that the zeros removed (2 per axis); an axis of one pixel gets no zeros and
    so no gain.
    """
    b, c, h, w = images.shape
    if not (2 * h - 1 <= size[0] <= 2 * h and 2 * w - 1 <= size[1] <= 2 * w):
        raise ValueError(f"pyr_up: cannot upsample {h}x{w} to {tuple(size)}; expected {2 * h}x{2 * w} or one less")
    if min(size) > 2:  # reflect padding throughout: the polyphase form gives the same numbers with less work
        return _up_axis(_up_axis(images, taps, 3, size[1]), taps, 2, size[0])
    sparse = images.new_zeros(b, c, size[0], size[1])
    sparse[..., ::2, ::2] = images
    gain = (2.0 if size[0] > h else 1.0) * (2.0 if size[1] > w else 1.0)
    return blur(sparse, taps).mul_(gain)


def _up_axis(x: Tensor, taps: Tensor, dim: int, n: int) -> Tensor:
    """Zero insertion and blur x2 along ``dim`` (to ``n`` in {2h-1, 2h} samples, n > 2), computed per phase.

    On the zero-filled grid, an even output ``2i`` sees the coarse samples i-1, i, i+1 through taps 0, 2, 4 and
    an odd output ``2i+1`` sees i and i+1 through taps 1 and 3; so each phase is a short filter on the coarse
    signal and no zeros are stored or multiplied. Reflect padding of the fine grid is, on the coarse grid, a
    reflection at the start, a reflection at the end when ``n`` is odd (the last fine sample is a coarse one)
    and a repetition of the last sample when ``n`` is even. The terms are added in the blur's order, so the
    result is bit for bit that of the zero-filled blur.
    """
    h = x.shape[dim]
    t0, t1, t2, t3, t4 = (2.0 * float(t) for t in taps)  # x2: the gain that restores the mean per axis
    last = x.narrow(dim, h - 2, 1) if n % 2 == 1 else x.narrow(dim, h - 1, 1)
    padded = torch.cat([x.narrow(dim, 1, 1), x, last], dim=dim)  # coarse samples -1 .. h
    before, after = padded.narrow(dim, 0, h), padded.narrow(dim, 2, h)
    even = (before * t0).add_(x, alpha=t2).add_(after, alpha=t4)
    odd = (x * t1).add_(after, alpha=t3)
    return torch.stack([even, odd], dim=dim + 1).flatten(dim, dim + 1).narrow(dim, 0, n)  # e0 o0 e1 o1 ...


def laplacian_pyramid(images: Tensor, levels: int, taps: Tensor) -> tuple[list[Tensor], Tensor]:
    """Split (B, C, H, W) into ``levels`` band-pass images (finest first) and the low-pass residual.

    Band ``i`` has shape (B, C, h_i, w_i) with ``h_0 = H`` and ``h_{i+1} = ceil(h_i / 2)``; the residual has the
    size of the next level, ``ceil(h_{levels-1} / 2)``.
    """
    bands = []
    current = images
    for _ in range(levels):
        down = pyr_down(current, taps)
        bands.append(current - pyr_up(down, current.shape[-2:], taps))
        current = down
    return bands, current


def collapse(bands: Sequence[Tensor], lowpass: Tensor, weights: Sequence[Tensor] | None, taps: Tensor) -> Tensor:
    """Rebuild coarse to fine: ``F = lowpass``; for each band from the coarsest, ``F = up(F) + L_i * G_i``.

    ``weights[i]`` is (B, 1, h_i, w_i) and broadcasts over channels; ``None`` means every weight is one (plain
    reconstruction). The low-pass residual is never weighted.
    """
    result = lowpass
    for i in reversed(range(len(bands))):
        # In place on the fresh upsampled tensor: saves full-resolution allocations, which dominate on CPU.
        result = pyr_up(result, bands[i].shape[-2:], taps)
        result = result.add_(bands[i]) if weights is None else result.addcmul_(bands[i], weights[i])
    return result


# ------------------------------------------------------------------------------------------------ weights


def level_sizes(height: int, width: int, levels: int) -> list[tuple[int, int]]:
    """(h_i, w_i) of the ``levels`` bands of an H x W image: each level is ``ceil`` of half the previous one."""
    sizes = [(height, width)]
    for _ in range(levels - 1):
        h, w = sizes[-1]
        sizes.append(((h + 1) // 2, (w + 1) // 2))
    return sizes


def _axis_gaussian(centre: Tensor, length: int, scale: int, sigma: float) -> Tensor:
    """exp(-(k * scale - centre)^2 / (2 sigma^2)) for k in range(length): (B,) centres -> (B, length)."""
    positions = torch.arange(length, dtype=centre.dtype, device=centre.device) * scale
    return torch.exp(-((positions - centre[:, None]) ** 2) / (2.0 * sigma**2))


def band_weights(fixations: Tensor, sizes: Sequence[tuple[int, int]], sigma: float) -> list[Tensor]:
    """Gaussian weight map of each pyramid level: a list of (B, 1, h_i, w_i) tensors in [0, 1].

    ``fixations`` (B, 2) are (x, y) in full-resolution pixels, used as given (no clamping here). ``sizes[i]`` is
    level ``i``'s (h_i, w_i); its pixel (u, v) sits at full-resolution (u * 2**i, v * 2**i). ``sigma`` is in
    full-resolution pixels at every level, so the fall-off is the same in image space. The map equals exactly 1
    where the level's grid hits the fixation.
    """
    if sigma <= 0 or not math.isfinite(sigma):
        raise ValueError(f"sigma must be a positive finite number of pixels, got {sigma}")
    weights = []
    for i, (h, w) in enumerate(sizes):
        # The 2-D Gaussian is separable: an outer product of two 1-D profiles costs O(h + w) exponentials.
        gx = _axis_gaussian(fixations[:, 0], w, 2**i, sigma)
        gy = _axis_gaussian(fixations[:, 1], h, 2**i, sigma)
        weights.append((gy[:, :, None] * gx[:, None, :]).unsqueeze(1))
    return weights


# ------------------------------------------------------------------------------------------------ input checks


def _check_images(images: Tensor) -> None:
    if not isinstance(images, Tensor) or images.ndim != 4:
        shape = tuple(images.shape) if isinstance(images, Tensor) else type(images).__name__
        raise ValueError(f"images must have shape (B, C, H, W), got {shape}")
    if not images.is_floating_point():
        raise ValueError(f"images must be a floating-point tensor, got {images.dtype}")


def _checked_fixations(images: Tensor, fixations: Tensor) -> Tensor:
    """Validate (B, 2) fixations and clamp them into the image: x to [0, W-1], y to [0, H-1] (pixels).

    Returns them in the images' dtype and device. +-inf clamps to the edge like any other outside value.
    """
    batch, _, height, width = images.shape
    if not isinstance(fixations, Tensor) or fixations.ndim != 2 or fixations.shape[1] != 2:
        shape = tuple(fixations.shape) if isinstance(fixations, Tensor) else type(fixations).__name__
        raise ValueError(f"fixations must have shape (B, 2) of (x, y) pixels, got {shape}")
    if fixations.shape[0] != batch:
        shape = tuple(fixations.shape)
        raise ValueError(f"fixations must have shape (B, 2) with B = {batch} (the image batch), got {shape}")
    fix = fixations.to(device=images.device, dtype=images.dtype)
    if torch.isnan(fix).any():
        raise ValueError("fixations contain NaN; every sample needs a finite (x, y) fixation in pixels")
    # A gaze just off the frame should still foveate the nearest edge rather than blur the whole image.
    x = fix[:, 0].clamp(0.0, width - 1.0)
    y = fix[:, 1].clamp(0.0, height - 1.0)
    return torch.stack([x, y], dim=1)


# ------------------------------------------------------------------------------------------------ the module


class Foveator(torch.nn.Module):
    """Batched Geisler-Perry foveation with a ``levels``-band Laplacian pyramid.

    Args:
        sigma: Gaussian width in full-resolution pixels; ``None`` means ``min(H, W) / 6`` of each input.
        levels: number of band-pass levels (>= 1); the low-pass residual is ``2**levels`` times smaller.

    The blur taps are a non-persistent buffer: ``.to(device)`` moves them, checkpoints do not store them. Inputs
    of another dtype or device than the buffer still work (the taps are cast to the input).
    """

    taps: Tensor

    def __init__(self, sigma: float | None = None, levels: int = 5) -> None:
        super().__init__()
        if levels < 1:
            raise ValueError(f"levels must be >= 1, got {levels}")
        if sigma is not None and (sigma <= 0 or not math.isfinite(sigma)):
            raise ValueError(f"sigma must be a positive finite number of pixels, got {sigma}")
        self.sigma = sigma
        self.levels = levels
        self.register_buffer("taps", binomial_taps(), persistent=False)

    def forward(self, images: Tensor, fixations: Tensor, weights_one: bool = False) -> Tensor:
        """Foveate (B, C, H, W) images at (B, 2) fixations (x, y) in pixels; returns (B, C, H, W), input dtype.

        Fixations outside the image are clamped to it (x to [0, W-1], y to [0, H-1]); NaN fixations raise
        ValueError. ``weights_one=True`` sets every band weight to one, which reconstructs the input exactly (a
        test of the pyramid, not foveation).
        """
        _check_images(images)
        fix = _checked_fixations(images, fixations)
        taps = self.taps.to(device=images.device, dtype=images.dtype)
        bands, lowpass = laplacian_pyramid(images, self.levels, taps)
        weights = None
        if not weights_one:
            height, width = images.shape[-2:]
            sigma = default_sigma(height, width) if self.sigma is None else self.sigma
            weights = band_weights(fix, [band.shape[-2:] for band in bands], sigma)
        return collapse(bands, lowpass, weights, taps)

    def extra_repr(self) -> str:
        return f"sigma={self.sigma}, levels={self.levels}"


def foveate(
    images: Tensor, fixations: Tensor, sigma: float | None = None, levels: int = 5, weights_one: bool = False
) -> Tensor:
    """Foveate a batch in one pass: (B, C, H, W) images, (B, 2) fixations (x, y) in pixels -> (B, C, H, W).

    ``sigma`` is in full-resolution pixels (default ``min(H, W) / 6``). Fixations outside the image are clamped
    into it; NaN fixations and wrong shapes raise ValueError. See :class:`Foveator`.
    """
    # No .to(device) needed: forward casts the taps to the input's device and dtype.
    return Foveator(sigma, levels)(images, fixations, weights_one=weights_one)


def foveate_per_sample(
    images: Tensor, fixations: Tensor, sigma: float | None = None, levels: int = 5, weights_one: bool = False
) -> Tensor:
    """:func:`foveate` one sample at a time (a Python loop over the batch, as the reference does).

    Kept as the baseline for benchmarks and as an oracle for the batched version; same arguments and result.
    """
    _check_images(images)
    fix = _checked_fixations(images, fixations)
    model = Foveator(sigma, levels)
    outputs = [model(images[b : b + 1], fix[b : b + 1], weights_one=weights_one) for b in range(images.shape[0])]
    return torch.cat(outputs, dim=0) if outputs else images.clone()
