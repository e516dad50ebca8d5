"""``drive-demo``: the README's main job on the embedded synthetic default.

For now: generate the ``small`` synthetic dataset, validate it, and summarise each split as the readers see
it. Training and evaluation join this job as they land.
"""

from __future__ import annotations

import argparse
import sys

from ..data import open_dataset
from ..data.summary import format_summary, summarize
from ..data.synthetic.pipeline import load_preset, synthesize
from ..seeding import seed_everything


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="drive-demo", description=__doc__)
    parser.add_argument("--preset", default="small", help="synthetic preset (configs/synth/<preset>.yaml)")
    parser.add_argument("--out", default=None, help="dataset root (default: data/synthetic/<preset>)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    seed_everything(args.seed)
    cfg = load_preset(args.preset, seed=args.seed)
    out = args.out or f"data/synthetic/{cfg.name}"
    if synthesize(cfg, out, workers=args.workers):
        return 1
    for layout in cfg.formats:
        splits = ["training", "testing"] if layout == "dad" else list(cfg.dada_small.splits)
        for split in splits:
            dataset = open_dataset(f"{out}/{layout}", layout, split, frame_interval=5 if layout != "dad" else 1)
            print(format_summary(f"{layout}/{split} (as read, every {dataset.frame_interval} frames)",
                                 summarize(dataset)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
