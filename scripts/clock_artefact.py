"""How much video AUC a clock earns: the label-blind optimum of the anticipation loss, scored under ``corrected``.

A score that depends only on the step (the same for every clip) knows nothing of any clip, so a protocol that
measures anticipation should give it video AUC 0.5. This script takes the best such score for DRIVE's
anticipation cross-entropy (``drive.agent.losses.anticipation_loss``): at each step, the positives' total loss
weight over the positives' weight plus the negatives' count (the minimiser of the loss over one number per
step). It scores that clock on simulated clips under ``corrected`` as it stands (every frame of a negative,
every pre-accident frame of a positive) and under two remedies, side by side:

* ``matched``: each negative scored on its first w steps, w matched to the positives' pre-accident lengths
  (``corrected``'s ``negatives="matched"``: the i-th negative in order gets the ((i + 0.5) / n)-quantile);
* ``no post-accident loss``: the clock that minimises the loss without positives' frames at or after the
  accident, scored as ``corrected`` scores today.

Accident positions are fractions of the clip (``--positions LOW-HIGH ...``); clips are ``--steps`` steps at
``--fps`` steps per second, half of them positive::

    python scripts/clock_artefact.py [--clips 2000] [--steps 30] [--fps 6] [--positions 0.8-0.9 0.6-0.85 0.2-0.95]
"""

from __future__ import annotations

import argparse

import numpy as np

from drive.evaluation import evaluate
from drive.evaluation.protocols.corrected import matched_windows as corrected_windows


def simulate(clips: int, steps: int, low: float, high: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Labels (half positive) and accident steps (-1 for negatives) at uniform fractions in [low, high]."""
    rng = np.random.default_rng(seed)
    labels = np.arange(clips) % 2
    toas = np.where(labels == 1, np.minimum((rng.uniform(low, high, clips) * steps).astype(int), steps - 1), -1)
    return labels, toas


def loss_weights(toas: np.ndarray, steps: int, fps: float, post_accident: bool) -> np.ndarray:
    """(clips, steps) weight of each positive frame in the anticipation loss: exp(-max(0, toa - t - 1)) in
    seconds, full from 1 s before the accident on; 0 from the accident on without ``post_accident``."""
    t = np.arange(steps) / fps
    toa_s = toas[:, None] / fps
    weights = np.exp(-np.clip(toa_s - t[None] - 1, 0, None))
    if not post_accident:
        weights = np.where(np.arange(steps)[None] < toas[:, None], weights, 0.0)
    return weights


def clock(labels: np.ndarray, toas: np.ndarray, steps: int, fps: float, post_accident: bool) -> np.ndarray:
    """The label-blind optimum: per step, W_pos / (W_pos + N_neg), which minimises the summed loss
    -sum_pos w log p - sum_neg log(1 - p) over one score p per step."""
    positive = labels == 1
    w_pos = loss_weights(toas[positive], steps, fps, post_accident).sum(axis=0)
    n_neg = float((~positive).sum())
    return w_pos / (w_pos + n_neg)


def matched_windows(labels: np.ndarray, toas: np.ndarray, steps: int) -> np.ndarray:
    """Per negative, in order: its window under ``corrected``'s ``negatives="matched"`` (the positives'
    pre-accident lengths at the negatives' quantiles, at least 1 step, at most the clip)."""
    fps = np.ones(len(labels))  # one rate for every clip: durations and windows in steps alike
    ends = corrected_windows(labels, toas, fps, np.full(len(labels), steps))
    return ends[labels == 0]


def video_auc(score: np.ndarray, labels: np.ndarray, toas: np.ndarray, fps: float,
              windows: np.ndarray | None = None) -> float:
    """``corrected``'s video AUC of one clock score given to every clip (negatives cut to ``windows``)."""
    scores, negative = [], iter(windows if windows is not None else [])
    for label in labels:
        scores.append(score if label == 1 or windows is None else score[: next(negative)])
    return evaluate(scores, labels, toas, fps, protocol="corrected", negatives="whole")["auc_video"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", type=int, default=2000)
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--fps", type=float, default=6.0)
    parser.add_argument("--positions", nargs="+", default=["0.8-0.9", "0.6-0.85", "0.2-0.95"])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    print("| accident at | post-accident share of the positives' loss weight | corrected (today) | "
          "matched negatives | no post-accident loss |")
    print("|---|---|---|---|---|")
    for i, span in enumerate(args.positions):
        low, high = (float(v) for v in span.split("-"))
        labels, toas = simulate(args.clips, args.steps, low, high, args.seed + i)
        weights = loss_weights(toas[labels == 1], args.steps, args.fps, post_accident=True)
        after = np.arange(args.steps)[None] >= toas[labels == 1][:, None]
        share = float(weights[after].sum() / weights.sum())
        paper = clock(labels, toas, args.steps, args.fps, post_accident=True)
        dropped = clock(labels, toas, args.steps, args.fps, post_accident=False)
        today = video_auc(paper, labels, toas, args.fps)
        matched = video_auc(paper, labels, toas, args.fps, matched_windows(labels, toas, args.steps))
        no_post = video_auc(dropped, labels, toas, args.fps)
        print(f"| {low:.0%}-{high:.0%} of the clip | {share:.0%} | {today:.3f} | {matched:.3f} | {no_post:.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
