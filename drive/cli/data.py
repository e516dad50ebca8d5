"""``drive-data``: validate a dataset, or summarise one split of it."""

from __future__ import annotations

import argparse
import logging
import sys

from ..data import DatasetError, detect_format, open_dataset
from ..data.summary import format_summary, summarize
from ..data.validate import VALIDATORS, validate


def _format(root: str, name: str) -> str:
    if name != "auto":
        return name
    chosen = detect_format(root)
    print(f"{root}: detected the {chosen} layout", file=sys.stderr)
    return chosen


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="drive-data", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    check = commands.add_parser("validate", help="check every list entry and file; one line per problem")
    check.add_argument("root")
    check.add_argument("--format", default="auto", choices=["auto", *VALIDATORS])
    info = commands.add_parser("summary", help="decode one split and describe it")
    info.add_argument("root")
    info.add_argument("--format", default="auto", choices=["auto", *VALIDATORS])
    info.add_argument("--split", default="training")
    info.add_argument("--frame-interval", type=int, default=1)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        fmt = _format(args.root, args.format)
        if args.command == "validate":
            problems = validate(args.root, fmt)
            for line in problems:
                print(line)
            print(f"{args.root}: {len(problems)} problem(s) in the {fmt} layout", file=sys.stderr)
            return 1 if problems else 0
        dataset = open_dataset(args.root, fmt, args.split, frame_interval=args.frame_interval)
        print(format_summary(f"{args.root} [{fmt}, {args.split}]", summarize(dataset)))
        return 0
    except DatasetError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
