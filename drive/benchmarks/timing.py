"""Medians of repeated timings, interleaved when several things are compared, and the machine's matmul rate.

Every comparison the benchmarks report is a ratio of two medians taken in the same process, the repeats of the
compared runners alternating (A, B, A, B, ...) so that a change in the machine's load affects both alike.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import torch


def synchronize(device: torch.device) -> None:
    """Wait for queued GPU work (timings of asynchronous CUDA calls would otherwise measure the launch only)."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def interleaved_medians(runners: dict[str, Callable[[], object]], repeats: int, device: torch.device,
                        warmup: int = 1) -> dict[str, float]:
    """Median seconds of each runner over ``repeats`` calls, taken in turn after ``warmup`` untimed calls."""
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    for _ in range(warmup):
        for run in runners.values():
            run()
    synchronize(device)
    times: dict[str, list[float]] = {name: [] for name in runners}
    for _ in range(repeats):
        for name, run in runners.items():
            start = time.perf_counter()
            run()
            synchronize(device)
            times[name].append(time.perf_counter() - start)
    return {name: statistics.median(values) for name, values in times.items()}


MATMUL_N = 2048
MATMUL_FLOPS = 2 * MATMUL_N**3
"""Floating-point operations of the reference product."""


def matmul_runner(device: torch.device) -> Callable[[], object]:
    """A float32 (N, N) @ (N, N) product: the reference rate that achieved GFLOP/s are compared with."""
    a, b = (torch.randn(MATMUL_N, MATMUL_N, device=device) for _ in range(2))
    return lambda: a @ b
