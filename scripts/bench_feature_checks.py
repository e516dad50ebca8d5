"""What the feature anticipators' whole-split preflight costs on features of the `bench` data's shape.

``drive-train-baseline`` reads every clip of every split once before its first epoch (damaged files, NaN, empty
clips, boxes out of order, another (slots, dim)). This writes a feature folder of the bench features' shape
(1,000 + 150 + 300 clips of 48 steps, 1 + 19 slots of 160 float16 numbers: ``drive-features --config-name
features_bench`` on the bench data), in drive-features' own file format, and times that pass beside one read of
the training split as an epoch does it (side by side, in one run)::

    python scripts/bench_feature_checks.py [--scale 1.0] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from drive.data import open_dataset
from drive.data.validate import feature_clip_problems

SPLITS = {"training": 1000, "validation": 150, "testing": 300}
STEPS, SLOTS, DIM = 48, 20, 160


def write_split(root: Path, split: str, clips: int, rng: np.random.Generator) -> None:
    folder = root / "features" / split
    folder.mkdir(parents=True)
    for i in range(clips):
        label = i % 2
        det = np.zeros((STEPS, SLOTS - 1, 6), np.float32)
        det[:, :3] = [10, 10, 40, 40, 1, 1]
        np.savez(folder / f"{i:04d}.npz", data=rng.normal(size=(STEPS, SLOTS, DIM)).astype(np.float16), det=det,
                 labels=np.array([1 - label, label]), ID=np.array(f"{split}/{i:04d}"),
                 toa=np.int64(40 if label else -1), fps=np.float64(6.0), frame_size=np.array([120, 288]))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scale", type=float, default=1.0, help="fraction of the bench's clips to write")
    parser.add_argument("--out", type=Path, default=None, help="also write the figures here as JSON")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        counts = {split: max(2, round(n * args.scale)) for split, n in SPLITS.items()}
        for split, n in counts.items():
            write_split(root, split, n, rng)
        size = sum(p.stat().st_size for p in root.rglob("*.npz"))
        started = time.perf_counter()
        problems = []
        for split in counts:
            problems += feature_clip_problems(open_dataset(root, "dad_features", split))[0]
        check = time.perf_counter() - started
        train = open_dataset(root, "dad_features", "training")
        started = time.perf_counter()
        for i in range(len(train)):
            train[i]
        epoch = time.perf_counter() - started
    figures = {"clips": counts, "megabytes": round(size / 2**20, 1), "check_seconds": round(check, 2),
               "training_read_seconds": round(epoch, 2), "problems": len(problems)}
    print(json.dumps(figures, indent=2))
    print(f"whole-split check of {sum(counts.values())} clips ({figures['megabytes']} MB): {check:.2f} s; one read "
          f"of the {counts['training']} training clips, as an epoch does it: {epoch:.2f} s "
          f"(ratio {check / epoch:.2f})")
    if args.out:
        args.out.write_text(json.dumps(figures, indent=2))
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
