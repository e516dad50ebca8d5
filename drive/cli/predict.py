"""``drive-predict VIDEO --checkpoint CKPT``: a trained agent's per-frame accident score and fixation on any
video file (any size, length and frame rate), as CSV and JSON, and optionally an overlay MP4.

The video is streamed: memory is bounded by the agent's input size, not by the video's length or resolution.
"""

from __future__ import annotations

import argparse
import hashlib
import logging
import sys
from pathlib import Path

from ..fileio import output_problems, remove_stale
from ..inference.predict import predict

OUTPUTS = ("predictions.csv", "predictions.json", "overlay.mp4")


def default_out(video: str | Path) -> Path:
    """``predictions/<name>-<digest>``: the video's name, for people, and 8 hex digits of its full path, so that
    two videos of one name (DADA-2000's ``1/001.avi`` and ``2/001.avi``) never share a folder."""
    path = Path(video).resolve()
    return Path("predictions") / f"{path.stem}-{hashlib.sha1(str(path).encode()).hexdigest()[:8]}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="drive-predict", description=__doc__)
    parser.add_argument("video")
    parser.add_argument("--checkpoint", required=True, help="an agent checkpoint of drive-train (e.g. best.pt)")
    parser.add_argument("--out", default=None,
                        help="output folder (default: predictions/<video name>-<8 hex digits of its full path>)")
    parser.add_argument("--overlay", action="store_true", help="also write overlay.mp4")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the outputs of an earlier drive-predict there (an earlier overlay.mp4 too)")
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args(argv)
    # Warnings (e.g. a frame rate far from the agent's training rate) are printed to stderr as they are found.
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s: %(message)s")
    out = Path(args.out) if args.out else default_out(args.video)
    if problems := output_problems(out, OUTPUTS, args.overwrite):
        print(f"error: {'; '.join(problems)}", file=sys.stderr)
        return 2
    try:
        result = predict(args.video, args.checkpoint, out, overlay=args.overlay, device=args.device)
    except (ValueError, OSError) as err:  # a bad video or checkpoint: DatasetError and CheckpointError name it
        print(f"error: {err}", file=sys.stderr)
        return 2
    if not args.overlay:  # with --overwrite: no earlier overlay is left beside the new numbers
        remove_stale(out, ("overlay.mp4",))
    peak = max(result["steps"], key=lambda r: r["score"])
    print(f"{len(result['steps'])} steps at {result['fps']:.2f} per second; highest score {peak['score']:.3f} "
          f"at {peak['time']:.2f} s; written to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
