"""``drive-eval``: metrics of a score dump (or of a checkpoint played over a split) under any list of
protocols, with baselines, a table and plots."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..evaluation.protocols import PROTOCOLS
from ..evaluation.report import BASELINES, evaluate_dump, load_dump, markdown, plots, write_report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="drive-eval", description=__doc__)
    parser.add_argument("dump", nargs="?", help="a score dump (test_scores.npz of drive-train)")
    parser.add_argument("--checkpoint", help="instead of a dump: an agent checkpoint to play over --split")
    parser.add_argument("--split", default="testing", help="with --checkpoint: the split of its training data")
    parser.add_argument("--protocols", nargs="+", default=["corrected", "drive2021"], choices=sorted(PROTOCOLS))
    parser.add_argument("--baselines", nargs="*", default=list(BASELINES), choices=BASELINES)
    parser.add_argument("--bootstrap", type=int, default=0, help="resamples for 95%% intervals (0: none)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None, help="output folder (default: next to the dump, eval/)")
    args = parser.parse_args(argv)
    if (args.dump is None) == (args.checkpoint is None):
        parser.error("give either a score dump or --checkpoint")
    if args.checkpoint:
        from ..training.predict import score_split

        base = Path(args.out) if args.out else Path(args.checkpoint).parent.parent / f"eval_{args.split}"
        args.dump = score_split(args.checkpoint, args.split, base / "scores.npz")
    dump = load_dump(args.dump)
    out = Path(args.out) if args.out else Path(args.dump).parent / "eval"
    results = evaluate_dump(dump, args.protocols, args.baselines, args.bootstrap, args.seed)
    write_report(results, out)
    plots(dump, out)
    print(markdown(results))
    print(f"written to {out}: metrics.json, metrics.md, curves.png, scores.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
