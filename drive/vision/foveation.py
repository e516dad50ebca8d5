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

``filters="reference"`` swaps in the reference's own pyramid operators (kornia 0.2.2's ``PyrDown``/``PyrUp``,
spec section 3), for reproducing it:

* "down" is the same 5x5 blur followed by bilinear resampling by 0.5 with ``align_corners=False``, which is the
  mean of each 2x2 block, so a side of ``n`` pixels becomes ``floor(n / 2)`` (a trailing odd row or column is
  dropped) and level-``i`` pixel ``u`` sits at full-resolution ``u * 2**i + (2**i - 1) / 2``, the centre of the
  block it averages; the weights are placed there;
* "up" is bilinear upsampling to twice the size with ``align_corners=True``, then the same blur (no zeros, no
  gain), then a nearest-neighbour resize to the finer level's size where that is odd. Analysis and synthesis
  still share the operator, so unit weights still reconstruct the input exactly.

Both sets of filters keep constant images constant, so foveation commutes with a per-channel affine map such as
input standardisation (up to rounding).

``weights="reference"`` replaces the analytic weights by the reference's (spec section 3.1, B16), also for
reproducing it: a (2H-1)x(2W-1) Gaussian peaked at row H, column W, taken down level by level with the
reference's down-sampling (so slightly widened by its blur), and for each sample a window of each level cropped at
``trunc(size / 2 - fixation / 2**i)``. With the bank's off-centre peak and the truncation, level ``i``'s peak
sits 0.5 to 1.5 times ``2**i`` full-resolution pixels right of and below the fixation, and the window moves in
whole steps of the level's pixels.

By default, unlike the reference ``TorchFovea`` (spec section 3, bug B16), the weights are computed analytically
for the actual fixation: no precomputed (2H-1)x(2W-1) filter bank, no crops, no truncation of fractional
fixations, no Python loop over the batch.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor

__all__ = [
    "FOVEATION_WEIGHTS",
    "PYRAMID_FILTERS",
    "Foveator",
    "band_memory_factor",
    "band_weights",
    "binomial_taps",
    "blur",
    "collapse",
    "default_sigma",
    "foveate",
    "foveate_per_sample",
    "laplacian_pyramid",
    "level_sizes",
    "pyramid_elements",
    "pyr_down",
    "pyr_up",
    "reference_band_weights",
    "reference_filter_bank",
    "reference_pyr_down",
    "reference_pyr_up",
]

PYRAMID_FILTERS = ("project", "reference")
FOVEATION_WEIGHTS = ("analytic", "reference")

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


def reference_pyr_down(images: Tensor, taps: Tensor) -> Tensor:
    """The reference's down-sampling: (B, C, H, W) -> (B, C, H // 2, W // 2).

    The 5x5 blur (reflect padding), then bilinear resampling by 0.5 with ``align_corners=False``: output pixel
    ``k`` reads the blurred signal at ``2k + 0.5``, the mean of samples ``2k`` and ``2k + 1`` on each axis.
    """
    return F.interpolate(blur(images, taps), scale_factor=0.5, mode="bilinear", align_corners=False)


def reference_pyr_up(images: Tensor, size: tuple[int, int], taps: Tensor) -> Tensor:
    """The reference's up-sampling: (B, C, h, w) -> (B, C, *size), ``size`` in {2h, 2h+1} x {2w, 2w+1}.

    Bilinear upsampling to (2h, 2w) with ``align_corners=True`` (the corners of both grids coincide), the 5x5
    blur (reflect padding), then a nearest-neighbour resize to ``size`` when that is one larger (odd).
    """
    b, c, h, w = images.shape
    if not (2 * h <= size[0] <= 2 * h + 1 and 2 * w <= size[1] <= 2 * w + 1):
        raise ValueError(f"reference_pyr_up: cannot upsample {h}x{w} to {tuple(size)}; expected {2 * h}x{2 * w} "
                         "or one more")
    up = blur(F.interpolate(images, size=(2 * h, 2 * w), mode="bilinear", align_corners=True), taps)
    if tuple(up.shape[-2:]) != tuple(size):
        up = F.interpolate(up, size=tuple(size), mode="nearest")
    return up


def _pyramid_ops(filters: str):
    """(down, up) operators of a filter set, see :data:`PYRAMID_FILTERS`."""
    if filters == "project":
        return pyr_down, pyr_up
    if filters == "reference":
        return reference_pyr_down, reference_pyr_up
    raise ValueError(f"filters must be one of {PYRAMID_FILTERS}, got {filters!r}")


def laplacian_pyramid(images: Tensor, levels: int, taps: Tensor,
                      filters: str = "project") -> tuple[list[Tensor], Tensor]:
    """Split (B, C, H, W) into ``levels`` band-pass images (finest first) and the low-pass residual.

    Band ``i`` has shape (B, C, h_i, w_i) with ``h_0 = H`` and ``h_{i+1} = ceil(h_i / 2)`` (``floor`` with the
    reference filters); the residual has the size of the next level.
    """
    down_op, up_op = _pyramid_ops(filters)
    bands = []
    current = images
    for _ in range(levels):
        down = down_op(current, taps)
        bands.append(current - up_op(down, current.shape[-2:], taps))
        current = down
    return bands, current


def collapse(bands: Sequence[Tensor], lowpass: Tensor, weights: Sequence[Tensor] | None, taps: Tensor,
             filters: str = "project") -> Tensor:
    """Rebuild coarse to fine: ``F = lowpass``; for each band from the coarsest, ``F = up(F) + L_i * G_i``.

    ``weights[i]`` is (B, 1, h_i, w_i) and broadcasts over channels; ``None`` means every weight is one (plain
    reconstruction). The low-pass residual is never weighted. ``filters`` must be the pyramid's.
    """
    _, up_op = _pyramid_ops(filters)
    result = lowpass
    for i in reversed(range(len(bands))):
        # In place on the fresh upsampled tensor: saves full-resolution allocations, which dominate on CPU.
        result = up_op(result, bands[i].shape[-2:], taps)
        result = result.add_(bands[i]) if weights is None else result.addcmul_(bands[i], weights[i])
    return result


# ------------------------------------------------------------------------------------------------ weights


def level_sizes(height: int, width: int, levels: int, filters: str = "project") -> list[tuple[int, int]]:
    """(h_i, w_i) of the ``levels`` bands of an H x W image: each level is ``ceil`` of half the previous one
    (``floor`` with the reference filters)."""
    _pyramid_ops(filters)
    extra = 1 if filters == "project" else 0
    sizes = [(height, width)]
    for _ in range(levels - 1):
        h, w = sizes[-1]
        sizes.append(((h + extra) // 2, (w + extra) // 2))
    return sizes


def pyramid_elements(height: int, width: int, levels: int, filters: str = "project") -> int:
    """Values per channel that the ``levels`` bands and the low-pass residual of an H x W image hold.

    Over ``H * W`` this is the pyramid's memory in units of the image's (:func:`band_memory_factor`): each level
    is a quarter of the previous one, so it is about 4/3. With 5 levels and the project's filters it is exactly
    4/3 for 120x288 (46 080 / 34 560), 1.3330 for 480x640 (409 500 / 307 200: the residual, 15x20, is less than
    a third of the last band), 1.3335 for 48x112 and up to 1.36 for small odd sizes (``ceil`` rounds up: 1.3590
    for 37x53). The reference filters (``floor``) give at most as much (1.3326 for 120x288, 1.3141 for 37x53).
    """
    sizes = level_sizes(height, width, levels, filters)
    extra = 1 if filters == "project" else 0
    h, w = sizes[-1]
    return sum(a * b for a, b in sizes) + ((h + extra) // 2) * ((w + extra) // 2)


def band_memory_factor(height: int, width: int, levels: int = 5, filters: str = "project") -> float:
    """The pyramid's memory over the image's, in the same dtype: :func:`pyramid_elements` / (H * W)."""
    return pyramid_elements(height, width, levels, filters) / (height * width)


def _axis_gaussian(centre: Tensor, length: int, scale: int, sigma: float, shift: float = 0.0) -> Tensor:
    """exp(-(k * scale + shift - centre)^2 / (2 sigma^2)) for k in range(length): (B,) centres -> (B, length)."""
    positions = torch.arange(length, dtype=centre.dtype, device=centre.device) * scale
    if shift:
        positions = positions + shift
    return torch.exp(-((positions - centre[:, None]) ** 2) / (2.0 * sigma**2))


def band_weights(fixations: Tensor, sizes: Sequence[tuple[int, int]], sigma: float,
                 filters: str = "project") -> list[Tensor]:
    """Gaussian weight map of each pyramid level: a list of (B, 1, h_i, w_i) tensors in [0, 1].

    ``fixations`` (B, 2) are (x, y) in full-resolution pixels, used as given (no clamping here). ``sizes[i]`` is
    level ``i``'s (h_i, w_i); its pixel (u, v) sits at full-resolution (u * 2**i, v * 2**i), or at the centre
    of the 2**i x 2**i block it averages, (u * 2**i + (2**i - 1) / 2, ...), with the reference filters.
    ``sigma`` is in full-resolution pixels at every level, so the fall-off is the same in image space. The map
    equals exactly 1 where the level's grid hits the fixation.
    """
    _pyramid_ops(filters)
    if sigma <= 0 or not math.isfinite(sigma):
        raise ValueError(f"sigma must be a positive finite number of pixels, got {sigma}")
    weights = []
    for i, (h, w) in enumerate(sizes):
        # The 2-D Gaussian is separable: an outer product of two 1-D profiles costs O(h + w) exponentials.
        shift = 0.0 if filters == "project" else (2**i - 1) / 2.0
        gx = _axis_gaussian(fixations[:, 0], w, 2**i, sigma, shift)
        gy = _axis_gaussian(fixations[:, 1], h, 2**i, sigma, shift)
        weights.append((gy[:, :, None] * gx[:, None, :]).unsqueeze(1))
    return weights


def reference_filter_bank(height: int, width: int, sigma: float, levels: int,
                          dtype: torch.dtype = torch.float64, device: torch.device | str | None = None) -> list[Tensor]:
    """The reference's weight maps for H x W images: ``levels`` tensors, level ``i`` of shape (r_i, c_i).

    Level 0 is ``exp(-(x^2 + y^2) / (2 sigma^2))`` over column offsets ``x = -W .. W-2`` and row offsets
    ``y = -H .. H-2`` (one short at each end, B16: (2H-1) x (2W-1)), whose maximum, 1, is at row H, column W;
    level ``i + 1`` is :func:`reference_pyr_down` of level ``i``. Computed in float64, returned in ``dtype``.
    """
    if sigma <= 0 or not math.isfinite(sigma):
        raise ValueError(f"sigma must be a positive finite number of pixels, got {sigma}")
    rows, cols = 2 * height, 2 * width  # floor(factor * size) with the reference's factor 2
    xs = torch.arange(-(cols // 2), cols - cols // 2 - 1, dtype=torch.float64, device=device)
    ys = torch.arange(-(rows // 2), rows - rows // 2 - 1, dtype=torch.float64, device=device)
    base = torch.exp(-(xs[None, :] ** 2 + ys[:, None] ** 2) / (2.0 * sigma**2))
    current = (base / base.max())[None, None]
    taps = binomial_taps(torch.float64, device)
    bank = []
    for _ in range(levels):
        bank.append(current[0, 0].to(dtype))
        current = reference_pyr_down(current, taps)
    return bank


def reference_band_weights(fixations: Tensor, sizes: Sequence[tuple[int, int]], bank: Sequence[Tensor]) -> list[Tensor]:
    """The reference's weight map of each level: (B, 1, h_i, w_i) windows of :func:`reference_filter_bank`.

    Level ``i``'s window starts at column ``trunc(c_i / 2 - x / 2**i)`` and row ``trunc(r_i / 2 - y / 2**i)``
    for a fixation (x, y) in full-resolution pixels, (r_i, c_i) being the bank level's shape. For fixations
    inside the image the window always lies inside the bank; it is clamped to it otherwise (where the reference
    would crop a smaller window and stretch it).
    """
    weights = []
    for i, (h, w) in enumerate(sizes):
        level = bank[i]
        rows, cols = level.shape
        if h > rows or w > cols:
            raise ValueError(f"level {i} is {h}x{w}, larger than the reference weight map {rows}x{cols}")
        scaled = fixations.to(level.device) / 2**i
        left = torch.trunc(cols / 2 - scaled[:, 0]).long().clamp(0, cols - w)
        top = torch.trunc(rows / 2 - scaled[:, 1]).long().clamp(0, rows - h)
        index_y = top[:, None] + torch.arange(h, device=level.device)
        index_x = left[:, None] + torch.arange(w, device=level.device)
        weights.append(level[index_y[:, :, None], index_x[:, None, :]].unsqueeze(1))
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
    ``images`` only lends its shape, dtype and device (a pyramid's finest band serves as well).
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
        filters: the pyramid's down/up operators, "project" (decimation and zero insertion, the default) or
            "reference" (the reference's blur + bilinear resampling, which needs both sides >= ``2**levels``);
            see the module docstring.
        weights: the band weights, "analytic" (a Gaussian centred on the fixation at every level, the default)
            or "reference" (windows of the reference's precomputed, down-sampled Gaussian, cropped at truncated
            positions; built once per image size and kept, not saved in checkpoints).

    The blur taps are a non-persistent buffer: ``.to(device)`` moves them, checkpoints do not store them. Inputs
    of another dtype or device than the buffer still work (the taps are cast to the input).
    """

    taps: Tensor

    def __init__(self, sigma: float | None = None, levels: int = 5, filters: str = "project",
                 weights: str = "analytic") -> None:
        super().__init__()
        if levels < 1:
            raise ValueError(f"levels must be >= 1, got {levels}")
        _pyramid_ops(filters)
        if weights not in FOVEATION_WEIGHTS:
            raise ValueError(f"weights must be one of {FOVEATION_WEIGHTS}, got {weights!r}")
        if sigma is not None and (sigma <= 0 or not math.isfinite(sigma)):
            raise ValueError(f"sigma must be a positive finite number of pixels, got {sigma}")
        self.sigma = sigma
        self.levels = levels
        self.filters = filters
        self.weights = weights
        self._banks: dict[tuple, list[Tensor]] = {}
        self.register_buffer("taps", binomial_taps(), persistent=False)

    def forward(self, images: Tensor, fixations: Tensor, weights_one: bool = False) -> Tensor:
        """Foveate (B, C, H, W) images at (B, 2) fixations (x, y) in pixels; returns (B, C, H, W), input dtype.

        Fixations outside the image are clamped to it (x to [0, W-1], y to [0, H-1]); NaN fixations raise
        ValueError. ``weights_one=True`` sets every band weight to one, which reconstructs the input exactly (a
        test of the pyramid, not foveation).
        """
        _check_images(images)
        fix = _checked_fixations(images, fixations)
        bands, lowpass = self.pyramid(images)
        return self._collapse(bands, lowpass, fix, weights_one)

    def pyramid(self, images: Tensor) -> tuple[list[Tensor], Tensor]:
        """The Laplacian bands (finest first) and low-pass residual that :meth:`forward` splits ``images`` into.

        They do not depend on the fixation, so they can be computed once per frame and kept; a frame's bands do
        not depend on the other frames of the batch nor on the memory layout, so they can be computed in any
        batch and gathered later. :meth:`collapse_at` finishes the foveation.
        """
        _check_images(images)
        taps = self.taps.to(device=images.device, dtype=images.dtype)
        if self.filters == "reference" and min(images.shape[-2:]) < 2**self.levels:
            raise ValueError(f"the reference filters halve each side (rounding down) {self.levels} times: the "
                             f"images need H, W >= {2**self.levels}, got {tuple(images.shape[-2:])}")
        return laplacian_pyramid(images, self.levels, taps, self.filters)

    def collapse_at(self, bands: Sequence[Tensor], lowpass: Tensor, fixations: Tensor,
                    weights_one: bool = False) -> Tensor:
        """Foveate from a pyramid made by :meth:`pyramid`: weight each band at the (B, 2) fixations and collapse.

        The result is bit for bit ``forward(images, fixations)`` of the images the pyramid was made of: the same
        clamping, the same weights and the same floating-point operations in the same order.
        """
        if len(bands) != self.levels:
            raise ValueError(f"expected {self.levels} bands, got {len(bands)}")
        _check_images(bands[0])
        return self._collapse(bands, lowpass, _checked_fixations(bands[0], fixations), weights_one)

    def _collapse(self, bands: Sequence[Tensor], lowpass: Tensor, fix: Tensor, weights_one: bool) -> Tensor:
        """Weights at the clamped fixations ``fix`` and the weighted collapse (``bands[0]`` has the frame's size)."""
        finest = bands[0]
        taps = self.taps.to(device=finest.device, dtype=finest.dtype)
        weights = None
        if not weights_one:
            height, width = finest.shape[-2:]
            sigma = default_sigma(height, width) if self.sigma is None else self.sigma
            sizes = [band.shape[-2:] for band in bands]
            if self.weights == "analytic":
                weights = band_weights(fix, sizes, sigma, self.filters)
            else:
                weights = reference_band_weights(fix, sizes, self._bank(height, width, sigma, finest))
        return collapse(bands, lowpass, weights, taps, self.filters)

    def band_elements(self, height: int, width: int) -> int:
        """Values per channel of one H x W frame's pyramid (every band and the low-pass residual)."""
        return pyramid_elements(height, width, self.levels, self.filters)

    def _bank(self, height: int, width: int, sigma: float, like: Tensor) -> list[Tensor]:
        """The reference weight maps for this image size, built on first use and kept (a few per size)."""
        key = (height, width, float(sigma), like.dtype, like.device)
        if key not in self._banks:
            if len(self._banks) >= 8:
                self._banks.pop(next(iter(self._banks)))
            self._banks[key] = reference_filter_bank(height, width, sigma, self.levels, like.dtype, like.device)
        return self._banks[key]

    def extra_repr(self) -> str:
        return f"sigma={self.sigma}, levels={self.levels}, filters={self.filters!r}, weights={self.weights!r}"


def foveate(
    images: Tensor, fixations: Tensor, sigma: float | None = None, levels: int = 5, weights_one: bool = False,
    filters: str = "project", weights: str = "analytic",
) -> Tensor:
    """Foveate a batch in one pass: (B, C, H, W) images, (B, 2) fixations (x, y) in pixels -> (B, C, H, W).

    ``sigma`` is in full-resolution pixels (default ``min(H, W) / 6``). Fixations outside the image are clamped
    into it; NaN fixations and wrong shapes raise ValueError. See :class:`Foveator` (``filters`` and ``weights``
    included).
    """
    # No .to(device) needed: forward casts the taps to the input's device and dtype.
    return Foveator(sigma, levels, filters, weights)(images, fixations, weights_one=weights_one)


def foveate_per_sample(
    images: Tensor, fixations: Tensor, sigma: float | None = None, levels: int = 5, weights_one: bool = False,
    filters: str = "project", weights: str = "analytic",
) -> Tensor:
    """:func:`foveate` one sample at a time (a Python loop over the batch, as the reference does).

    Kept as the baseline for benchmarks and as an oracle for the batched version; same arguments and result.
    """
    _check_images(images)
    fix = _checked_fixations(images, fixations)
    model = Foveator(sigma, levels, filters, weights)
    outputs = [model(images[b : b + 1], fix[b : b + 1], weights_one=weights_one) for b in range(images.shape[0])]
    return torch.cat(outputs, dim=0) if outputs else images.clone()
