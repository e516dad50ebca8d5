"""``drive-bench --nproc N``: env steps per second on one device, then on N devices at once (one process each,
the way N torchrun processes of ``drive-train`` step their own envs), and the scaling efficiency.

Each process builds the synthetic setting's observer and batched env on its own device (``cuda:<rank>``), plays
one untimed episode (the bottom-up cache fills), waits for the others at a barrier, and times whole batched
steps; the efficiency is the mean per-process rate on N devices over the rate of one alone (1.0: N times the
throughput). It needs N GPUs for a figure that means something; on the CPU the same code runs (the test suite
checks it that way), but processes sharing cores measure the cores, so ``drive-bench`` skips it there.
"""

from __future__ import annotations

import multiprocessing
import statistics
import time

import numpy as np


def _worker(rank: int, setting_name: str, device: str, steps: int, quick: bool, barrier, results) -> None:
    import torch

    from ..env import BatchDashCamEnv, EnvConfig
    from ..seeding import seed_everything
    from ..vision.attention import AttentionObserver, BottomUpCache
    from ..vision.saliency import build_saliency_model
    from .sections import benchmark_clips, setting
    from .timing import synchronize

    if device == "cpu":
        torch.set_num_threads(1)
    dev = torch.device(f"cuda:{rank}" if device.startswith("cuda") else "cpu")
    s = setting(setting_name, quick)
    seed_everything(0)
    observer = AttentionObserver(build_saliency_model(s.model).to(dev).eval(), cache=BottomUpCache(4096), device=dev)
    dataset = benchmark_clips(s, 2 * s.batch)
    env = BatchDashCamEnv(dataset, observer, EnvConfig(), batch_size=s.batch)
    rng = np.random.default_rng(rank)
    env.reset(seed=rank)
    for _ in range(len(dataset) * s.frames // s.batch):  # every clip once: the cache is warm
        env.step(rng.uniform(-1, 1, (s.batch, 3)).astype(np.float32))
    barrier.wait()
    synchronize(dev)
    begin = time.perf_counter()
    for _ in range(steps):
        env.step(rng.uniform(-1, 1, (s.batch, 3)).astype(np.float32))
    synchronize(dev)
    results.put((rank, steps * s.batch / (time.perf_counter() - begin)))


def _rates(count: int, setting_name: str, device: str, steps: int, quick: bool) -> list[float]:
    context = multiprocessing.get_context("spawn")
    barrier, results = context.Barrier(count), context.Queue()
    processes = [context.Process(target=_worker, args=(rank, setting_name, device, steps, quick, barrier, results))
                 for rank in range(count)]
    for process in processes:
        process.start()
    rates = dict(results.get(timeout=1800) for _ in processes)
    for process in processes:
        process.join()
        if process.exitcode:
            raise RuntimeError(f"a scaling benchmark process exited with {process.exitcode}")
    return [rates[rank] for rank in range(count)]


def scaling(nproc: int, device: str = "cuda", setting_name: str = "synthetic", steps: int = 200,
            repeats: int = 3, quick: bool = False) -> dict:
    """Env steps/s (transitions: frames of every slot) of one process alone and of each of ``nproc`` processes
    at once, medians of ``repeats`` runs, and the efficiency ``mean(per process on nproc) / alone``."""
    alone = statistics.median(_rates(1, setting_name, device, steps, quick)[0] for _ in range(repeats))
    runs = [_rates(nproc, setting_name, device, steps, quick) for _ in range(repeats)]
    each = [statistics.median(run[rank] for run in runs) for rank in range(nproc)]
    return {"nproc": nproc, "device": device, "setting": setting_name, "steps": steps,
            "env_steps_per_s_alone": alone, "env_steps_per_s_per_process": each,
            "env_steps_per_s_total": sum(each), "scaling_efficiency": statistics.mean(each) / alone}


def skip_reason(nproc: int, device: str) -> str | None:
    """Why ``drive-bench --nproc N`` cannot measure scaling here (None when it can)."""
    import torch

    if not device.startswith("cuda"):
        return (f"--nproc {nproc} measures one process per GPU; with --device {device} the processes would share "
                "this machine's cores, which measures the cores, not the scaling (use --device cuda)")
    if torch.cuda.device_count() < nproc:
        return f"--nproc {nproc} needs {nproc} CUDA devices; this machine has {torch.cuda.device_count()}"
    return None
