#!/usr/bin/env python
"""Summarise a sweep: mean ± std and a 95% interval per metric across seeds, per configuration.

    python scripts/aggregate_runs.py multirun/train/2026-12-14_10-00-00 [--split test] [--json out.json]

Every run folder below SWEEP_DIR with a ``results.json`` counts; runs are grouped by their overrides without
the seed (see drive.evaluation.sweeps). The interval is Student's t over seeds.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from drive.data.video import atomic_write_text
from drive.evaluation.sweeps import aggregate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sweep_dir", type=Path)
    parser.add_argument("--split", default="test", choices=["test", "val"])
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    table = aggregate(args.sweep_dir, args.split)
    if not table:
        raise SystemExit(f"{args.sweep_dir}: no results.json below it")
    for name, metrics in table.items():
        n = max(m["n"] for m in metrics.values())
        print(f"{name}  ({n} run{'s' if n != 1 else ''})")
        for metric, m in metrics.items():
            print(f"  {metric:<20} {m['mean']:10.4f} ± {m['std']:.4f}   95% CI [{m['ci_low']:.4f}, {m['ci_high']:.4f}]")
    if args.json:
        atomic_write_text(args.json, json.dumps(table, indent=2))


if __name__ == "__main__":
    main()
