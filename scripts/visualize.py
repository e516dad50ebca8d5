#!/usr/bin/env python
"""Attention figures and overlay videos of a trained run, without Jupyter.

    python scripts/visualize.py RUN_DIR --clips 0 3 --split testing [--out RUN_DIR/figures]

For each clip: ``clip<i>_attention.png`` (frames with fixations, bottom-up, foveated top-down, fused maps),
``clip<i>_score.png``, ``clip<i>_fixations.png``, ``clip<i>_intervention.png`` (attended region masked) and
``clip<i>_overlay.mp4``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")  # files only, no window

from drive.data import DataConfig, open_split
from drive.inference.attention_record import record_attention
from drive.inference.predict import load_run
from drive.visualization import attention_grid, fixation_trajectory, intervention_plot, score_curve, write_overlay_video


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--clips", type=int, nargs="+", default=[0])
    parser.add_argument("--split", default="testing")
    parser.add_argument("--checkpoint", default="best.pt")
    parser.add_argument("--mask-radius", type=float, default=None, help="pixels (default: a tenth of the width)")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    payload, env_cfg, observer, agent = load_run(args.run_dir / "checkpoints" / args.checkpoint)
    dataset = open_split(DataConfig(**payload["config"]["data"]), args.split)
    out = args.out or args.run_dir / "figures"
    out.mkdir(parents=True, exist_ok=True)

    def policy(obs, hidden):
        result = agent.act(obs, hidden, deterministic=True)
        return result[0], result[-1]

    for index in args.clips:
        record = record_attention(policy, agent.initial_hidden, dataset, index, observer, env_cfg)
        radius = args.mask_radius or record["frames"].shape[2] / 10
        masked = record_attention(policy, agent.initial_hidden, dataset, index, observer, env_cfg, radius)
        steps = list(np.linspace(1, len(record["score"]) - 1, 5).astype(int))
        for name, figure in (("attention", attention_grid(record, steps)), ("score", score_curve(record)),
                             ("fixations", fixation_trajectory(record)),
                             ("intervention", intervention_plot(record, masked))):
            figure.savefig(out / f"clip{index}_{name}.png", dpi=100)
        write_overlay_video(record, out / f"clip{index}_overlay.mp4")
        print(f"clip {index} ({record['video_id']}): figures and overlay in {out}")


if __name__ == "__main__":
    main()
