#!/usr/bin/env python
"""Peak memory (RSS) of drive-predict on a generated video of a given length and size.

    python scripts/bench_predict_memory.py --checkpoint runs/x/checkpoints/best.pt --frames 1800 \
        --size 1080x1920 --fps 6 --overlay

The video is made of a few distinct smooth frames (MJPG, fast to write); drive-predict runs in a child of a
fresh helper process, whose ``RUSAGE_CHILDREN`` peak is then the predictor's alone. ``--command`` replaces
``python -m drive.cli.predict`` by another predictor taking the same arguments (VIDEO --checkpoint CKPT --out
DIR [--overlay]), e.g. an older version, to compare on the same input.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import tempfile
from pathlib import Path

from drive.benchmarks.memory import peak_rss_mb, write_pattern_video


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", required=True)
    parser.add_argument("--frames", type=int, default=600)
    parser.add_argument("--size", default="480x640", help="HxW of the generated video")
    parser.add_argument("--fps", type=float, default=6.0)
    parser.add_argument("--overlay", action="store_true")
    parser.add_argument("--command", default=None, help="predictor command (default: python -m drive.cli.predict)")
    parser.add_argument("--json", default=None, help="also write the figures here")
    args = parser.parse_args(argv)
    h, w = (int(v) for v in args.size.lower().split("x"))
    command = shlex.split(args.command) if args.command else [sys.executable, "-m", "drive.cli.predict"]
    with tempfile.TemporaryDirectory() as tmp:
        video = Path(tmp) / "bench.avi"
        write_pattern_video(video, args.frames, (h, w), args.fps)
        run = [*command, str(video), "--checkpoint", args.checkpoint, "--out", str(Path(tmp) / "out")]
        peak, wall, _ = peak_rss_mb(run + (["--overlay"] if args.overlay else []))
    result = {"frames": args.frames, "size": [h, w], "fps": args.fps, "overlay": args.overlay,
              "command": shlex.join(command), "peak_rss_mb": round(peak, 1), "wall_s": round(wall, 1)}
    print(f"{args.frames} frames of {h}x{w} at {args.fps:g} fps{' with overlay' if args.overlay else ''}: "
          f"peak RSS {peak:.0f} MB, {wall:.1f} s")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
