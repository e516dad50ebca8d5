#!/usr/bin/env python
"""The learning benchmark's report: a sweep of drive-train (configs/bench.yaml) -> docs/results.md and its
learning-curve figure.

    python scripts/make_results_table.py multirun/bench/<stamp> [--speed outputs/benchmarks/speed.json]

Every run's test score dump (test_scores.npz) is evaluated under the `corrected` and `drive2021` protocols;
runs are grouped by their overrides without the seed, and each metric is given as mean ± the half-width of a
95% t-interval over seeds. The `random` bound is scored with one seed per training seed; the `oracle` (score
from the simulator's time to collision) is deterministic. All runs must share one test split. The learning
curves are the validation metrics of every epoch. With --speed, the drive-bench table is included.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from drive.data.video import atomic_write_text
from drive.evaluation.report import evaluate_dump, load_dump
from drive.evaluation.sweeps import interval, runs_by_configuration, summarize

PROTOCOLS = ("corrected", "drive2021")
COLUMNS = [  # (protocol, metric, header, unit scale)
    ("corrected", "auc_video", "AUC video", 1), ("corrected", "ap", "AP", 1), ("corrected", "mtta", "mTTA s", 1),
    ("corrected", "tta_r80", "TTA@R80 s", 1),
    ("drive2021", "auc_video", "AUC video", 1), ("drive2021", "ap", "AP", 1), ("drive2021", "mtta", "mTTA s", 1),
]
LABELS = {  # experiment override -> row label, in table order
    "experiment=drive": "DRIVE: sac_rae, dynamic fusion",
    "experiment=ablation_no_rae": "sac_mlp (no RAE encoder)",
    "experiment=ablation_sl": "sl (supervised losses only)",
    "experiment=ablation_detached_actor": "sac_rae, actor_rl_gradient=false (reference, B2)",
    "experiment=ablation_no_fixation": "sac_rae without fixation loss and reward",
    "experiment=ablation_static_fusion": "sac_rae, static fusion (rho 0.97)",
}
DRIVE_ROW = "experiment=drive"


def evaluate_runs(sweep: Path) -> tuple[dict, dict, dict]:
    """({configuration: {protocol: [metrics per seed]}}, {configuration: [results.json per seed]}, first dump)."""
    scored, summaries, reference = {}, {}, None
    for name, runs in runs_by_configuration(sweep).items():
        scored[name] = {p: [] for p in PROTOCOLS}
        summaries[name] = []
        for run in runs:
            dump_path = run / "test_scores.npz"
            if not dump_path.is_file():
                raise SystemExit(f"{run}: results.json without test_scores.npz (an unfinished or older run)")
            dump = load_dump(dump_path)
            if reference is None:
                reference = dump
            elif list(dump["video_ids"]) != list(reference["video_ids"]):
                raise SystemExit(f"{dump_path}: another test split than the sweep's first run; rows would not compare")
            metrics = evaluate_dump(dump, list(PROTOCOLS))["model"]
            for protocol in PROTOCOLS:
                scored[name][protocol].append(metrics[protocol])
            summaries[name].append(json.loads((run / "results.json").read_text()))
    return scored, summaries, reference


def _items(configuration: str) -> list[str]:
    return [] if configuration == "(defaults)" else configuration.split(",")


def shared_overrides(groups: dict) -> list[str]:
    """The overrides every configuration of the sweep has (listed once, not in each row's name)."""
    sets = [set(_items(name)) for name in groups]
    return sorted(set.intersection(*sets)) if len(sets) > 1 else []


def distinct_overrides(groups: dict) -> dict:
    """The groups renamed by what sets them apart (``experiment=drive`` rather than the whole command line)."""
    common = set(shared_overrides(groups))
    renamed = {",".join(i for i in _items(name) if i not in common) or "(defaults)": v for name, v in groups.items()}
    if len(renamed) != len(groups):
        raise ValueError(f"configurations collide once their shared overrides are dropped: {sorted(groups)}")
    return renamed


def bounds(dump: dict, seeds: int) -> dict:
    """{"random": {protocol: [metrics per seed]}, "oracle": {protocol: [metrics]}} on the sweep's test split."""
    out = {"random": {p: [] for p in PROTOCOLS}}
    for seed in range(seeds):
        result = evaluate_dump(dump, list(PROTOCOLS), ["random"], seed=seed)["random"]
        for protocol in PROTOCOLS:
            out["random"][protocol].append(result[protocol])
    if "risk" in dump:
        result = evaluate_dump(dump, list(PROTOCOLS), ["oracle"])["oracle"]
        out["oracle"] = {p: [result[p]] for p in PROTOCOLS}
    return out


def cell(stats: dict | None) -> str:
    if stats is None:
        return ""
    if stats["n"] == 1:
        return f"{stats['mean']:.3f}"
    return f"{stats['mean']:.3f} ± {stats['half_width']:.3f}"


def table(rows: dict[str, dict]) -> list[str]:
    """Markdown rows: one per system, the COLUMNS as mean ± 95% half-width."""
    head = " | ".join(f"{h} ({'c' if p == 'corrected' else 'd'})" for p, _, h, _ in COLUMNS)
    lines = [f"| system | seeds | {head} |", "|---|---|" + "---|" * len(COLUMNS)]
    for label, per_protocol in rows.items():
        stats = {p: summarize(per_protocol[p]) for p in PROTOCOLS}
        n = max(s["n"] for s in stats["corrected"].values())
        lines.append(f"| {label} | {n} | " + " | ".join(cell(stats[p].get(m)) for p, m, _, _ in COLUMNS) + " |")
    return lines


def learning_curves(summaries: dict, path: Path) -> None:
    """Validation video AUC and mTTA per epoch, mean over seeds with the 95% band, one line per configuration."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    for name, runs in summaries.items():
        for ax, metric in zip(axes, ("auc_video", "mtta"), strict=True):
            epochs = min(len(r["history"]) for r in runs)
            values = np.array([[h["val"].get(metric, np.nan) for h in r["history"][:epochs]] for r in runs])
            stats = [interval(values[:, e]) for e in range(epochs)]
            x = np.arange(1, epochs + 1)
            mean = np.array([s["mean"] for s in stats])
            half = np.nan_to_num(np.array([s["half_width"] for s in stats]))
            ax.plot(x, mean, marker="o", label=LABELS.get(name, name))
            ax.fill_between(x, mean - half, mean + half, alpha=0.15)
    for ax in axes:
        ax.xaxis.get_major_locator().set_params(integer=True)
    axes[0].set(xlabel="epoch", ylabel="validation AUC (videos)", title="validation AUC, corrected protocol")
    axes[1].set(xlabel="epoch", ylabel="validation mTTA (s)", title="validation mTTA, corrected protocol")
    axes[0].legend(fontsize=7, loc="lower right")
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")
    figure.savefig(tmp, dpi=110)
    plt.close(figure)
    os.replace(tmp, path)


def targets(rows: dict) -> list[str]:
    """The issue's learning targets, checked against the measured rows."""
    if DRIVE_ROW not in rows:
        return []
    drive = {p: summarize(rows[DRIVE_ROW][p]) for p in PROTOCOLS}
    random = {p: summarize(rows["random"][p]) for p in PROTOCOLS}
    auc = drive["corrected"]["auc_video"]
    lines = [f"- test video AUC (corrected) of DRIVE ≥ 0.90: **{auc['mean']:.3f} ± {auc['half_width']:.3f}** — "
             f"{'met' if auc['mean'] >= 0.90 else 'not met'}."]
    if "oracle" in rows:
        oracle = summarize(rows["oracle"]["corrected"])["mtta"]["mean"]
        mtta = drive["corrected"]["mtta"]["mean"]
        share = mtta / oracle if oracle > 0 else float("nan")
        lines.append(f"- mTTA (corrected) ≥ 70% of the oracle's: DRIVE {mtta:.2f} s, oracle {oracle:.2f} s, "
                     f"**{100 * share:.0f}%** — {'met' if share >= 0.70 else 'not met'}.")
    for protocol in PROTOCOLS:
        ours, chance = drive[protocol]["auc_video"], random[protocol]["auc_video"]
        margin = ours["mean"] - chance["mean"]
        needed = ours["half_width"] + chance["half_width"]
        lines.append(f"- DRIVE ahead of random ({protocol}, video AUC) by more than the intervals: margin "
                     f"{margin:.3f} against {needed:.3f} (sum of the two half-widths) — "
                     f"{'met' if margin > needed else 'not met'}.")
    return lines


def machine_line(summaries: dict) -> str:
    first = next(iter(summaries.values()))[0]
    m = first.get("machine")
    seconds = [r.get("wall_seconds") for runs in summaries.values() for r in runs if r.get("wall_seconds")]
    took = f"; {len(seconds)} runs, {np.median(seconds) / 60:.1f} min each (median)" if seconds else ""
    if not m:
        return f"code {first.get('code_version')}{took}"
    gpu = f", GPU {m['gpu']}" if m.get("gpu") else ", CPU only"
    return (f"{m['cpu']}, {m['cores']} cores, {m['torch_threads']} torch threads per run{gpu}; torch {m['torch']}, "
            f"Python {m['python']}; code {first.get('code_version')}{took}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sweep_dir", type=Path)
    parser.add_argument("--speed", type=Path, default=None, help="a drive-bench JSON to include")
    parser.add_argument("--out", type=Path, default=Path("docs/results.md"))
    parser.add_argument("--figure", type=Path, default=None, help="default: <out folder>/results_curves.png")
    parser.add_argument("--command", default=None, help="the sweep command to print (default: configs/bench.yaml's)")
    parser.add_argument("--note", default=None, help="a paragraph to add under the commands (e.g. about versions)")
    args = parser.parse_args(argv)
    scored, summaries, reference = evaluate_runs(args.sweep_dir)
    if not scored:
        raise SystemExit(f"{args.sweep_dir}: no results.json below it")
    common = shared_overrides(scored)
    scored, summaries = distinct_overrides(scored), distinct_overrides(summaries)
    order = [k for k in LABELS if k in scored] + sorted(k for k in scored if k not in LABELS)
    seeds = max(len(v["corrected"]) for v in scored.values())
    rows = {name: scored[name] for name in order} | bounds(reference, seeds)
    labelled = {LABELS.get(k, k) if k not in ("random", "oracle") else f"bound: {k}": v for k, v in rows.items()}
    figure = args.figure or args.out.parent / "results_curves.png"
    learning_curves({k: summaries[k] for k in order}, figure)
    n_test, n_pos = len(reference["labels"]), int(np.sum(reference["labels"]))
    sweep_command = args.command or "OMP_NUM_THREADS=1 drive-train --config-name bench -m hydra/launcher=local_parallel"
    lines = [
        "# Results", "",
        "## Learning benchmark (synthetic `bench` preset)", "",
        f"Held-out test split: {n_test} clips ({n_pos} accidents), scored once per run with the checkpoint chosen "
        "on validation. Cells are mean ± half-width of the 95% t-interval over seeds; (c) is the `corrected` "
        "protocol, (d) `drive2021` (see `drive.evaluation.protocols.describe`). `random` is uniform scores (one "
        "seed per training seed), `oracle` scores exp(-time to collision / 1 s) from the simulator.", "",
        *table(labelled), "",
        *([f"Every run: `{' '.join(common)}`.", ""] if common else []),
        f"![learning curves]({os.path.relpath(figure, args.out.parent)})", "",
        "### Targets", "", *targets(rows), "",
        "### How to regenerate", "",
        "```bash",
        "drive-synth synth=bench workers=2                      # the data (also made on first use)",
        "drive-train-saliency --config-name bench_saliency      # the saliency network every run shares",
        f"{sweep_command}",
        f"python scripts/make_results_table.py {args.sweep_dir}"
        + (f" --speed {args.speed}" if args.speed else ""),
        "```", "",
        f"Machine: {machine_line({k: summaries[k] for k in order})}.", "",
        *([args.note, ""] if args.note else []),
    ]
    if args.speed:
        from drive.cli.bench import markdown as speed_markdown

        report = json.loads(args.speed.read_text())
        lines += ["## Speed (`drive-bench`)", "", speed_markdown(report), "",
                  f"Regenerate: `drive-bench --device {report['device']}`.", ""]
        if not report.get("gpu"):
            lines += ["No GPU was available where these figures were measured, so there is no GPU table yet; "
                      "`drive-bench --device cuda` makes the same table on one.", ""]
    atomic_write_text(args.out, "\n".join(lines))
    print("\n".join(lines))
    print(f"written to {args.out} and {figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
