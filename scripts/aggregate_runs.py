#!/usr/bin/env python
"""Summarise a sweep: mean ± std and a 95% interval per test metric across seeds, per configuration.

    python scripts/aggregate_runs.py multirun/train/2026-12-14_10-00-00 [--split test] [--json out.json]

Every run folder below SWEEP_DIR with a ``results.json`` counts. Runs are grouped by their resolved config with
``seed`` removed (read from ``.hydra/overrides.yaml`` when present, so the groups are named by their overrides).
The interval is mean ± t(0.975, n-1) · std / sqrt(n) (Student's t over seeds).
"""

from __future__ import annotations

import argparse
import json
import math
from collections import defaultdict
from pathlib import Path

import numpy as np
from scipy import stats


def configuration(run: Path) -> str:
    """The run's overrides without the seed, e.g. ``agent=sl``; '(defaults)' when only the seed was set."""
    overrides = run / ".hydra" / "overrides.yaml"
    if overrides.is_file():
        items = [line.strip().lstrip("- ").strip() for line in overrides.read_text().splitlines() if line.strip()]
        items = [i.strip("'\"") for i in items if not i.strip("'\"").startswith(("seed=", "hydra."))]
        return ",".join(sorted(items)) or "(defaults)"
    return run.parent.name


def aggregate(sweep: Path, split: str = "test") -> dict[str, dict[str, dict[str, float]]]:
    groups: dict[str, list[dict]] = defaultdict(list)
    for path in sorted(sweep.rglob("results.json")):
        groups[configuration(path.parent)].append(json.loads(path.read_text())[split])
    table: dict[str, dict[str, dict[str, float]]] = {}
    for name, runs in groups.items():
        numeric = [{k for k, v in r.items() if isinstance(v, (int, float)) and not isinstance(v, bool)} for r in runs]
        metrics = sorted(set().union(*numeric))
        table[name] = {}
        for metric in metrics:
            values = np.array([r[metric] for r in runs if metric in r], dtype=float)
            n, mean = len(values), float(values.mean())
            std = float(values.std(ddof=1)) if n > 1 else 0.0
            half = float(stats.t.ppf(0.975, n - 1) * std / math.sqrt(n)) if n > 1 else float("nan")
            table[name][metric] = {"n": n, "mean": mean, "std": std, "ci_low": mean - half, "ci_high": mean + half}
    return table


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
        args.json.write_text(json.dumps(table, indent=2))


if __name__ == "__main__":
    main()
