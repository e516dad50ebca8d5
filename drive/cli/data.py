"""``drive-data``: validate a dataset, or summarise one split of it."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from ..data import DatasetError, open_dataset
from ..data.registry import describe_nested, layouts_at, nested_layouts
from ..data.summary import format_summary, summarize
from ..data.validate import VALIDATORS, validate

VERBS = {"validate": "validate", "summary": "summarise"}


def _format(root: str, name: str, command: str) -> str:
    """The layout to read: ``name``, or the one found at ``root`` when ``name`` is ``auto``.

    The messages suggest this command's ``--format`` option; a folder that holds datasets in subfolders (what
    ``drive-synth`` writes) gets them named, with the command to run on each.
    """
    if name != "auto":
        return name
    if not Path(root).is_dir():
        raise DatasetError(root, "dataset root is not a folder")
    found = layouts_at(root)
    if len(found) == 1:
        print(f"{root}: detected the {found[0]} layout", file=sys.stderr)
        return found[0]
    choices = f"pass --format, one of {sorted(VALIDATORS)}"
    if found:
        raise DatasetError(root, f"found several layouts ({', '.join(found)}); {choices}")
    nested = nested_layouts(root)
    if nested:
        each = "each" if len(nested) > 1 else "it"
        raise DatasetError(root, f"{describe_nested(nested)}; {VERBS[command]} {each}, e.g. drive-data {command} "
                                 f"{nested[0][0]}")
    raise DatasetError(root, f"found no known layout; {choices}")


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
        fmt = _format(args.root, args.format, args.command)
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
