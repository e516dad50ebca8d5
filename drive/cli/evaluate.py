"""``drive-eval``: metrics of a score dump under any list of protocols, with baselines, a table and plots."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..evaluation.protocols import PROTOCOLS
from ..evaluation.report import BASELINES, evaluate_dump, load_dump, markdown, plots, write_report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="drive-eval", description=__doc__)
    parser.add_argument("dump", help="a score dump (test_scores.npz of drive-train)")
    parser.add_argument("--protocols", nargs="+", default=["corrected", "drive2021"], choices=sorted(PROTOCOLS))
    parser.add_argument("--baselines", nargs="*", default=list(BASELINES), choices=BASELINES)
    parser.add_argument("--bootstrap", type=int, default=0, help="resamples for 95%% intervals (0: none)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None, help="output folder (default: next to the dump, eval/)")
    args = parser.parse_args(argv)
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
