"""Peak memory of a command, and the long test-pattern video the drive-predict memory bound is measured on."""

from __future__ import annotations

import shlex
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np

HELPER = """
import resource, subprocess, sys
done = subprocess.run(sys.argv[1:], capture_output=True, text=True)
sys.stderr.write(done.stderr[-4000:])
print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
sys.exit(done.returncode)
"""


def write_pattern_video(path: Path, frames: int, size: tuple[int, int], fps: float) -> None:
    """An MJPG video of ``frames`` frames cycling through four smooth pictures (each shown three frames in a row)."""
    h, w = size
    yy, xx = np.mgrid[0:h, 0:w]
    distinct = []
    for k in range(4):
        image = np.zeros((h, w, 3), np.uint8)
        image[..., 0] = (xx * 255 // w + 60 * k) % 256
        image[..., 1] = (yy * 255 // h) % 256
        image[..., 2] = 40 * k
        cv2.circle(image, (w // 4 + k * w // 8, h // 2), max(1, h // 8), (255, 255, 255), -1)
        distinct.append(image)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
    if not writer.isOpened():
        raise OSError(f"{path}: cannot write MJPG")
    try:
        for i in range(frames):
            writer.write(distinct[(i // 3) % 4])
    finally:
        writer.release()


def peak_rss_mb(command: list[str], timeout: float | None = None) -> tuple[float, float, str]:
    """(peak RSS in MB, wall seconds, stderr) of ``command``, run as the child of a fresh helper process so
    that only its own peak counts (``RUSAGE_CHILDREN`` covers every child ever waited for); raises when it
    fails."""
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", HELPER, *command], capture_output=True, text=True,
                          timeout=timeout)
    if done.returncode != 0:
        raise RuntimeError(f"{shlex.join(command)} failed:\n{done.stderr}")
    return int(done.stdout.split()[-1]) / 1024, time.perf_counter() - started, done.stderr  # ru_maxrss: kB


