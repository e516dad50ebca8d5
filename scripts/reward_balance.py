#!/usr/bin/env python
"""Where a dataset's anticipation reward lies: for each positive clip, the share of its earliness weight
(the most a policy can earn from it, alarming on every step before the accident) that comes after the hazard's
onset and after its first visible cue (synthetic data: Clip.meta), beside what a negative earns for never
alarming.

    python scripts/reward_balance.py --data configs/data/synthetic_bench.yaml --split validation
    python scripts/reward_balance.py --data configs/data/synthetic_bench.yaml --horizon 3

A share near 0 means the reward pays for alarms raised before anything can be seen: a policy that cannot yet
tell the clips apart collects it by alarming at the start of every clip.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import torch
import yaml

from drive.data import DataConfig, open_split
from drive.env.config import EnvConfig
from drive.env.rewards import earliness_weight


def shares(dataset, horizon: float | None, limit: int | None = None) -> dict[str, np.ndarray]:
    """Per positive clip: total weight before the accident, and the shares after the onset and after the cue."""
    rows = {"total": [], "after_onset": [], "after_cue": [], "steps": []}
    for i in range(len(dataset)):
        clip = dataset[i]
        if clip.label != 1:
            continue
        if "onset" not in clip.meta:
            raise SystemExit(f"error: {clip.video_id} has no events (synthetic data only)")
        steps = clip.frames.shape[0]
        t = torch.arange(steps, dtype=torch.float32) / clip.fps
        w = earliness_weight(t, torch.full((steps,), clip.toa / clip.fps), horizon)[: clip.toa]
        total = float(w.sum())
        rows["total"].append(total)
        for key, event in (("after_onset", "onset"), ("after_cue", "cue")):
            start = clip.meta[event]
            rows[key].append(float(w[start:].sum()) / total if start is not None and total > 0 else np.nan)
        rows["steps"].append(steps)
        if limit is not None and len(rows["total"]) >= limit:
            break
    return {k: np.asarray(v, float) for k, v in rows.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default="configs/data/synthetic_bench.yaml", help="a data config file")
    parser.add_argument("--split", default="validation")
    parser.add_argument("--horizon", type=float, default=None, help="env.earliness_horizon, seconds (default: "
                                                                     "the paper's weight)")
    parser.add_argument("--clips", type=int, default=None, help="at most this many positive clips")
    args = parser.parse_args(argv)
    with open(args.data) as handle:
        data = DataConfig(**yaml.safe_load(handle))
    found = shares(open_split(data, args.split, maps=False), args.horizon, args.clips)
    negative = EnvConfig().negative_weight
    print(f"{len(found['total'])} positive clips of {data.root} [{args.split}], earliness horizon "
          f"{'the paper' if args.horizon is None else f'{args.horizon:g} s'}")
    print(f"most a positive can earn (sum of w_t before the accident): median {np.median(found['total']):.2f}")
    for key, name in (("after_onset", "the hazard onset"), ("after_cue", "the first visible cue")):
        values = found[key]
        print(f"share of it after {name}: median {np.nanmedian(values):.3f}, "
              f"90th percentile {np.nanpercentile(values, 90):.3f}")
    print(f"a negative's reward for never alarming: {negative} x {int(np.median(found['steps']))} steps = "
          f"{negative * np.median(found['steps']):.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
