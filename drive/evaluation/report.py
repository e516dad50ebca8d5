"""Evaluating a score dump under several protocols, with baselines, a markdown table and plots.

A score dump (``test_scores.npz`` of ``drive-train``) holds ``scores`` (N, T_max) padded with NaN, ``lengths``,
``labels``, ``toas`` (step indices, -1 for negatives), ``fps``, ``video_ids`` and optionally fixations and
``risk`` (synthetic time to collision, seconds) and the per-clip event steps ``onsets``, ``cues`` and
``near_miss_onsets`` (synthetic; -1 for none). Baselines go through the same path: ``random`` (uniform scores,
seeded), ``all_positive`` (1 everywhere), ``all_negative`` (0 everywhere) and, where the dump has what they read
(synthetic data; otherwise they are skipped):

* ``oracle``: score = exp(-TTC / 1 s), 1 at a collision, 0 with nothing on course (``risk``);
* ``onset_oracle``: 0 before the step at which the hazard turns onto its collision course, 1 from it on
  (``onsets``). Privileged and label-aware: only a positive has a hazard, so every negative scores 0;
* ``cue_oracle``: the same from the step at which the hazard first shows in the frame (``cues``, the visible
  cue: at least 16 unoccluded pixels of its box), the earliest a perfect observer of the pictures could know;
* ``manoeuvre_oracle``: the same from the first manoeuvre onset of either kind, the hazard's or the near
  miss's (``onsets``, ``near_miss_onsets``). Still privileged, but blind to which manoeuvre collides: what
  watching for manoeuvres alone is worth, since near misses use the same ones.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..fileio import atomic_write_text, partial_path
from .dumps import DumpError, load_dump
from .protocols import evaluate

__all__ = ["BASELINES", "NEEDS", "DumpError", "baseline_scores", "evaluate_dump", "load_dump", "markdown", "plots",
           "write_report"]

BASELINES = ("random", "all_positive", "all_negative", "oracle", "onset_oracle", "cue_oracle", "manoeuvre_oracle")
ORACLE_TIME_SCALE = 1.0  # seconds
#: What each privileged baseline reads from a dump; one whose keys a dump lacks does not apply to it.
NEEDS = {"oracle": ("risk",), "onset_oracle": ("onsets",), "cue_oracle": ("cues",),
         "manoeuvre_oracle": ("onsets", "near_miss_onsets")}


def applies(name: str, dump: dict) -> bool:
    """Whether baseline ``name`` can score ``dump`` (the privileged ones need their ground truth in it)."""
    return all(key in dump for key in NEEDS.get(name, ()))


def _step_scores(lengths, starts) -> list[np.ndarray]:
    """Per clip: 0 before step ``start``, 1 from it on; all 0 where ``start`` is -1 (no such event)."""
    return [(np.arange(n) >= start).astype(float) if start >= 0 else np.zeros(n)
            for n, start in zip(lengths, np.asarray(starts, int), strict=True)]


def baseline_scores(name: str, dump: dict, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    lengths = dump["lengths"]
    if name == "random":
        return [rng.random(n) for n in lengths]
    if name == "all_positive":
        return [np.ones(n) for n in lengths]
    if name == "all_negative":
        return [np.zeros(n) for n in lengths]
    if name == "oracle":
        if "risk" not in dump:
            raise ValueError("the oracle baseline needs the dump's risk signal (synthetic data only)")
        return [np.exp(-np.asarray(r, float) / ORACLE_TIME_SCALE) for r in dump["risk"]]
    if name in ("onset_oracle", "cue_oracle", "manoeuvre_oracle"):
        missing = [key for key in NEEDS[name] if key not in dump]
        if missing:
            raise ValueError(f"the {name} baseline needs the dump's {' and '.join(missing)} (synthetic data only)")
        if name == "manoeuvre_oracle":
            onsets, misses = np.asarray(dump["onsets"], int), np.asarray(dump["near_miss_onsets"], int)
            first = np.where((onsets >= 0) & ((misses < 0) | (onsets <= misses)), onsets, misses)
            return _step_scores(lengths, first)
        return _step_scores(lengths, dump["onsets" if name == "onset_oracle" else "cues"])
    raise ValueError(f"unknown baseline {name!r}; choose from {BASELINES}")


def evaluate_dump(dump: dict, protocols: list[str], baselines: list[str] = (), bootstrap: int = 0,
                  seed: int = 0, negatives: str = "matched") -> dict[str, dict[str, dict]]:
    """{system: {protocol: metrics}} for the dump's scores ("model") and each baseline that applies;
    ``negatives``: how ``corrected`` scores the negative clips ("whole" or "matched")."""
    systems = {"model": dump["scores"]}
    for name in baselines:
        if not applies(name, dump):  # a privileged baseline without its ground truth (real data)
            continue
        systems[name] = baseline_scores(name, dump, seed)
    fixation_args = {k: dump[k] for k in ("fixations", "gt_fixations", "gt_fixation_mask") if k in dump}
    if "fixations" in dump and not all(np.isfinite(f).all() for f in dump["fixations"]):
        fixation_args = {}  # a scorer without fixations (a probe writes NaN): no fixation metrics
    results: dict[str, dict[str, dict]] = {}
    for system, scores in systems.items():
        results[system] = {}
        for protocol in protocols:
            extra = dict(fixation_args) if system == "model" else {}
            if protocol == "corrected":
                extra["negatives"] = negatives
            results[system][protocol] = evaluate(scores, dump["labels"], dump["toas"], dump["fps"],
                                                 protocol=protocol, bootstrap=bootstrap, seed=seed, **extra)
    return results


def recall_note(protocol_results: dict[str, dict]) -> str | None:
    """The note under a protocol's table when some systems' recall exceeded 1 ({system: metrics}), else None.

    Under ``ustring2020`` a scorer whose smallest score is exactly 0 (the all-negative baseline, the oracles) gets
    a first threshold of 0, at which ``score * label >= 0`` makes every negative a true positive: recall is then
    above 1, and AP, the area under that curve, can be too (2 for the all-negative scorer on a balanced set). The
    protocol counts those negatives in ``n_negative_tps``."""
    over = [system for system, metrics in protocol_results.items() if metrics.get("n_negative_tps", 0) > 0]
    if not over:
        return None
    return (f"Recall exceeds 1 for {', '.join(over)}: the smallest score is exactly 0, so the first threshold is 0 "
            "and every negative counts as a true positive there (the reference code's `score * label >= 0`); AP "
            "can exceed 1.")


def markdown(results: dict[str, dict[str, dict]]) -> str:
    """One table per protocol: a row per metric, a column per system; under it a note naming the systems whose
    recall exceeded 1, if any (:func:`recall_note`)."""
    blocks = []
    systems = list(results)
    for protocol in next(iter(results.values())):
        keys = [k for k, v in results["model"][protocol].items() if isinstance(v, float) and "_ci_" not in k]
        lines = [f"### `{protocol}`", "", "| metric | " + " | ".join(systems) + " |",
                 "|---|" + "---|" * len(systems)]
        for key in keys:
            cells = []
            for system in systems:
                value = results[system][protocol].get(key)
                cells.append("" if value is None else f"{value:.4g}")
            lines.append(f"| {key} | " + " | ".join(cells) + " |")
        note = recall_note({system: results[system][protocol] for system in systems})
        if note:
            lines += ["", note]
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks) + "\n"


def _save_figure(figure, path: Path) -> None:
    """A PNG written under a temporary name and renamed into place (a crash never leaves half a picture)."""
    tmp = partial_path(path)
    figure.savefig(tmp, dpi=100)
    os.replace(tmp, path)


def plots(dump: dict, out_dir: str | Path) -> list[Path]:
    """Precision-recall and ROC (video level, max score before the accident), lead time against recall, and
    per-video score curves with the accident marked. PNG files; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sklearn.metrics import precision_recall_curve, roc_curve

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    labels, toas = dump["labels"], dump["toas"]
    fps = np.broadcast_to(dump["fps"], labels.shape)
    video = np.array([s[:t].max() if lab and t > 0 else (0.0 if lab else s.max())
                      for s, lab, t in zip(dump["scores"], labels, toas, strict=True)])
    paths = []
    figure, axes = plt.subplots(1, 3, figsize=(13, 4))
    precision, recall, _ = precision_recall_curve(labels, video)
    axes[0].plot(recall, precision)
    axes[0].set(xlabel="recall", ylabel="precision", title="precision-recall (videos)")
    fpr, tpr, _ = roc_curve(labels, video)
    axes[1].plot(fpr, tpr)
    axes[1].plot([0, 1], [0, 1], "k:")
    axes[1].set(xlabel="false positive rate", ylabel="true positive rate", title="ROC (videos)")
    thresholds = np.linspace(0, 1, 101)[1:]
    lead, rec = [], []
    positives = [(s, t, f) for s, lab, t, f in zip(dump["scores"], labels, toas, fps, strict=True) if lab]
    for th in thresholds:
        times = []
        for s, t, f in positives:
            hits = np.flatnonzero(s[:t] >= th)
            times.append((t - hits[0]) / f if len(hits) else 0.0)
        lead.append(np.mean(times))
        rec.append(np.mean([t > 0 and (s[:t] >= th).any() for s, t, _ in positives]))
    axes[2].plot(rec, lead, marker=".")
    axes[2].set(xlabel="recall", ylabel="mean lead time (s)", title="time to accident against recall")
    figure.tight_layout()
    paths.append(out_dir / "curves.png")
    _save_figure(figure, paths[-1])
    plt.close(figure)
    count = min(12, len(labels))
    figure, axes = plt.subplots((count + 3) // 4, 4, figsize=(13, 2.4 * ((count + 3) // 4)), squeeze=False)
    for ax, i in zip(axes.flat, range(count), strict=False):
        t = np.arange(len(dump["scores"][i])) / fps[i]
        ax.plot(t, dump["scores"][i])
        if labels[i]:
            ax.axvline(toas[i] / fps[i], color="r", linestyle="--")
        ax.set(ylim=(0, 1), title=f"{dump['video_ids'][i]} ({'accident' if labels[i] else 'normal'})")
    for ax in list(axes.flat)[count:]:
        ax.axis("off")
    figure.tight_layout()
    paths.append(out_dir / "scores.png")
    _save_figure(figure, paths[-1])
    plt.close(figure)
    return paths


def write_report(results: dict, out_dir: str | Path) -> None:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out_dir / "metrics.json", json.dumps(results, indent=2))
    atomic_write_text(out_dir / "metrics.md", markdown(results))
