"""Running a benchmark section in a fresh process and reporting its peak memory.

A process's peak resident set size only grows, so sections measured one after another in one process would
all report the largest so far. Each section therefore runs in its own spawned interpreter; its peak RSS (and,
on CUDA, the peak of PyTorch's allocator) is read there when the section ends. The ``idle`` section (imports
only) gives the floor that every figure includes: the interpreter, PyTorch and this package.
"""

from __future__ import annotations

import importlib
import multiprocessing
import resource
import sys
from concurrent.futures import ProcessPoolExecutor


def peak_rss_mb() -> float:
    """This process's peak resident set size in MiB (``ru_maxrss`` is KiB on Linux, bytes on macOS)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 2**20 if sys.platform == "darwin" else peak / 2**10


def _run_here(target: str, kwargs: dict, threads: int | None) -> dict:
    import torch

    if threads:
        torch.set_num_threads(threads)
    module, name = target.rsplit(":", 1)
    device = torch.device(kwargs.get("device", "cpu"))
    if device.type == "cuda":
        torch.cuda.reset_peak_memory_stats(device)
    result = getattr(importlib.import_module(module), name)(**kwargs)
    result["peak_rss_mb"] = peak_rss_mb()
    if device.type == "cuda":
        result["peak_cuda_mb"] = torch.cuda.max_memory_allocated(device) / 2**20
    result["threads"] = torch.get_num_threads()
    return result


def run_isolated(target: str, threads: int | None = None, **kwargs) -> dict:
    """Call ``module:function(**kwargs)`` in a new process; returns its dict with the process's peak memory
    (``peak_rss_mb``, and ``peak_cuda_mb`` when ``kwargs['device']`` is a CUDA device) and thread count."""
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=1, mp_context=context) as pool:
        return pool.submit(_run_here, target, kwargs, threads).result()
