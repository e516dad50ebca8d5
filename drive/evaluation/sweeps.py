"""Summaries of a Hydra sweep of ``drive-train``: runs grouped by configuration, mean and a 95% interval over
seeds.

A run is a folder with a ``results.json``; its configuration is its command-line overrides (from
``.hydra/overrides.yaml``) without ``seed`` and ``hydra.*``, so runs that differ only in the seed form one
group. The interval is Student's t over seeds: mean ± t(0.975, n-1) · std / sqrt(n).
"""

from __future__ import annotations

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


def runs_by_configuration(sweep: str | Path) -> dict[str, list[Path]]:
    """Run folders below ``sweep`` (those holding ``results.json``), grouped by :func:`configuration`."""
    groups: dict[str, list[Path]] = defaultdict(list)
    for path in sorted(Path(sweep).rglob("results.json")):
        groups[configuration(path.parent)].append(path.parent)
    return dict(groups)


def interval(values) -> dict[str, float]:
    """n, mean, std (ddof 1) and the 95% t-interval of the values; NaN bounds for a single value."""
    values = np.asarray(values, dtype=float)
    n = len(values)
    if n == 0:
        raise ValueError("an interval needs at least one value")
    mean = float(values.mean())
    std = float(values.std(ddof=1)) if n > 1 else 0.0
    half = float(stats.t.ppf(0.975, n - 1) * std / math.sqrt(n)) if n > 1 else float("nan")
    return {"n": n, "mean": mean, "std": std, "half_width": half, "ci_low": mean - half, "ci_high": mean + half}


def summarize(records: list[dict]) -> dict[str, dict[str, float]]:
    """:func:`interval` of every numeric metric across ``records`` (one metrics dict per seed)."""
    numeric = [{k for k, v in r.items() if isinstance(v, (int, float)) and not isinstance(v, bool)} for r in records]
    return {metric: interval([r[metric] for r in records if metric in r]) for metric in sorted(set().union(*numeric))}


def aggregate(sweep: str | Path, split: str = "test") -> dict[str, dict[str, dict[str, float]]]:
    """{configuration: {metric: interval}} of the ``split`` metrics in each run's ``results.json``."""
    return {name: summarize([json.loads((run / "results.json").read_text())[split] for run in runs])
            for name, runs in runs_by_configuration(sweep).items()}
