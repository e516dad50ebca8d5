"""Comparisons of two computations of the same numbers that differ in float rounding (a batch against single
samples, another memory layout, a stored fixture): the bound is relative to the values' own scale, so it holds on
any CPU, whose kernels round differently, instead of an absolute margin measured on one machine."""

from __future__ import annotations

import numpy as np


def worst_and_scale(actual, expected) -> tuple[float, float]:
    """(max |actual - expected|, max |expected|) in float64, shapes equal."""
    actual, expected = np.asarray(actual, dtype=np.float64), np.asarray(expected, dtype=np.float64)
    assert actual.shape == expected.shape, (actual.shape, expected.shape)
    return float(np.abs(actual - expected).max(initial=0.0)), float(np.abs(expected).max(initial=0.0))


def assert_close_to_scale(actual, expected, rel: float, what: str = "") -> None:
    """``max |actual - expected| <= rel * max |expected|`` (0 for an all-zero ``expected``), shapes equal."""
    worst, scale = worst_and_scale(actual, expected)
    assert worst <= rel * scale, f"{what}: max |difference| {worst:.3g} > {rel:g} x scale {scale:.3g}"
