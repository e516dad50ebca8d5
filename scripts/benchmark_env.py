#!/usr/bin/env python
"""Speed of the observation pipeline, measured side by side in one run.

For each setting (the synthetic default: the light network at 120x288; DRIVE's: MLNet at 480x640) it reports
  * foveation frames/s: the batched implementation against a per-sample loop, at batch B;
  * saliency forward time and achieved GFLOP/s against this machine's float32 matmul GFLOP/s;
  * env steps/s with the bottom-up cache (warm) and without it, and a step's cost in units of one saliency
    forward of the same batch (the reference pays two forwards per step; the target is <= 1.15).
Every figure is a median over repeats; every comparison is a ratio of two figures from this run.

    python scripts/benchmark_env.py                  # both settings, JSON to outputs/benchmarks/env.json
    python scripts/benchmark_env.py --only light --repeats 3
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time

import numpy as np
import torch

from drive.data.synthetic import SceneConfig, generate_clip
from drive.data.video import atomic_write_text
from drive.env import BatchDashCamEnv, EnvConfig
from drive.seeding import derive_rng, seed_everything
from drive.vision.attention import AttentionObserver, BottomUpCache
from drive.vision.foveation import foveate, foveate_per_sample
from drive.vision.saliency import build_saliency_model, count_conv_macs

SETTINGS = {
    # name: (model, frame size, env batch, frames per clip)
    "light": ("light", (120, 288), 8, 12),
    "mlnet": ("mlnet", (480, 640), 2, 4),
}


FOVEATION_BATCH = 8


def median_seconds(fn, repeats: int, warmup: int = 1) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def matmul_gflops(device: torch.device, repeats: int, n: int = 2048) -> float:
    a, b = torch.randn(n, n, device=device), torch.randn(n, n, device=device)

    def run():
        a @ b
        if device.type == "cuda":
            torch.cuda.synchronize()

    return 2 * n**3 / median_seconds(run, repeats) / 1e9


def synchronized(fn, device):
    def run():
        out = fn()
        if device.type == "cuda":
            torch.cuda.synchronize()
        return out
    return run


def clips(size: tuple[int, int], count: int, frames: int):
    cfg = SceneConfig(size=size, observers=1)
    return [generate_clip(cfg, derive_rng(0, "bench", i), frames, 6.0, i % 2, frames - 2 if i % 2 else None,
                          video_id=f"bench/{i}") for i in range(count)]


def env_step_seconds(dataset, observer, batch: int, repeats: int) -> float:
    """Median seconds of one batched step inside episodes (resets are not timed)."""
    env = BatchDashCamEnv(dataset, observer, EnvConfig(), batch_size=batch, autoreset=False)
    rng = np.random.default_rng(0)
    times = []
    for r in range(repeats + 1):  # the first pass warms the cache (and is not counted)
        env.reset(indices=[(r * batch + i) % len(dataset) for i in range(batch)])
        for _ in range(dataset[0].num_frames - 1):
            action = rng.uniform(-1, 1, (batch, 3)).astype(np.float32)
            start = time.perf_counter()
            env.step(action)
            if observer.device.type == "cuda":
                torch.cuda.synchronize()
            if r > 0:
                times.append(time.perf_counter() - start)
    return statistics.median(times)


def episode_seconds(dataset, observer, batch: int) -> float:
    """Seconds for whole episodes of ``batch`` clips, resets (and so bottom-up passes when uncached) included."""
    env = BatchDashCamEnv(dataset, observer, EnvConfig(), batch_size=batch, autoreset=False)
    action = np.zeros((batch, 3), np.float32)
    start = time.perf_counter()
    env.reset(indices=list(range(batch)))
    for _ in range(dataset[0].num_frames - 1):
        env.step(action)
    if observer.device.type == "cuda":
        torch.cuda.synchronize()
    return time.perf_counter() - start


def bench_setting(name: str, device: torch.device, repeats: int, matmul: float) -> dict:
    model_name, size, batch, frames = SETTINGS[name]
    seed_everything(0)
    model = build_saliency_model(model_name).to(device).eval()
    images = torch.rand(batch, 3, *size, device=device)
    frames8 = torch.rand(FOVEATION_BATCH, 3, *size, device=device)
    fixations = torch.stack([torch.rand(FOVEATION_BATCH) * size[1], torch.rand(FOVEATION_BATCH) * size[0]], 1)
    fixations = fixations.to(device)
    with torch.no_grad():
        forward = median_seconds(synchronized(lambda: model(images), device), repeats)
        fov = median_seconds(synchronized(lambda: foveate(frames8, fixations), device), repeats)
        fov_loop = median_seconds(synchronized(lambda: foveate_per_sample(frames8, fixations), device), repeats)
    flops = 2 * count_conv_macs(model, size) * batch
    dataset = clips(size, 2 * batch, frames)
    cached = AttentionObserver(model, cache=BottomUpCache(4096), device=device)
    uncached = AttentionObserver(model, cache=None, device=device)
    step_cached = env_step_seconds(dataset, cached, batch, repeats)
    episode_cached = statistics.median(episode_seconds(dataset, cached, batch) for _ in range(repeats))
    episode_uncached = statistics.median(episode_seconds(dataset, uncached, batch) for _ in range(repeats))
    steps = batch * (frames - 1)
    return {
        "model": model_name, "frame_size": list(size), "batch": batch, "frames_per_clip": frames,
        "foveation_fps_batched": FOVEATION_BATCH / fov, "foveation_fps_loop": FOVEATION_BATCH / fov_loop,
        "foveation_speedup": fov_loop / fov,
        "saliency_forward_ms": 1000 * forward, "saliency_gflops": flops / forward / 1e9,
        "saliency_fraction_of_matmul": flops / forward / 1e9 / matmul,
        "step_ms_cached": 1000 * step_cached, "step_over_forward": step_cached / forward,
        "env_steps_per_s_cached": steps / episode_cached, "env_steps_per_s_uncached": steps / episode_uncached,
        "cache_speedup": episode_uncached / episode_cached,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--only", choices=sorted(SETTINGS), action="append")
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's)")
    parser.add_argument("--out", default="outputs/benchmarks/env.json")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    matmul = matmul_gflops(device, args.repeats)
    report = {"device": str(device), "machine": platform.processor() or platform.machine(),
              "torch": torch.__version__, "threads": torch.get_num_threads(), "matmul_gflops": matmul,
              "settings": {}}
    if device.type == "cuda":
        report["gpu"] = torch.cuda.get_device_name(device)
    for name in args.only or list(SETTINGS):
        report["settings"][name] = bench_setting(name, device, args.repeats, matmul)
    atomic_write_text(args.out, json.dumps(report, indent=2))
    print(f"device {report['device']}, {report['threads']} threads, matmul {matmul:.1f} GFLOP/s")
    rows = [
        ("foveation frames/s, batched", "foveation_fps_batched", "{:.1f}"),
        ("foveation frames/s, per-sample loop", "foveation_fps_loop", "{:.1f}"),
        ("foveation batched / loop speed-up", "foveation_speedup", "{:.2f}x"),
        ("saliency forward (batch), ms", "saliency_forward_ms", "{:.1f}"),
        ("saliency GFLOP/s", "saliency_gflops", "{:.1f}"),
        ("saliency GFLOP/s / matmul GFLOP/s", "saliency_fraction_of_matmul", "{:.2f}"),
        ("env step (cache warm), ms", "step_ms_cached", "{:.1f}"),
        ("env step / saliency forward", "step_over_forward", "{:.2f}"),
        ("env steps/s, cache", "env_steps_per_s_cached", "{:.1f}"),
        ("env steps/s, no cache", "env_steps_per_s_uncached", "{:.1f}"),
        ("cache speed-up", "cache_speedup", "{:.2f}x"),
    ]
    names = list(report["settings"])
    header = " | ".join(f"{n} {report['settings'][n]['frame_size'][0]}x{report['settings'][n]['frame_size'][1]}"
                        f" B={report['settings'][n]['batch']}" for n in names)
    print(f"| metric | {header} |")
    print("|---|" + "---|" * len(names))
    for label, key, fmt in rows:
        print(f"| {label} | " + " | ".join(fmt.format(report["settings"][n][key]) for n in names) + " |")
    print(f"written to {args.out}")


if __name__ == "__main__":
    main()
