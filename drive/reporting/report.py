"""``drive-report``: any runs side by side, with intervals, paired on the same test split, as markdown, JSON and
figures.

    drive-report multirun/learning/sweep multirun/learning/probes "DRIVE (mine)=runs/a,runs/b" \
        --reference experiment=drive_plus --floor probe.features=bottom_up --bounds --per-seed --out report.md

Inputs, in any mix (see :func:`drive.reporting.runs.parse_inputs`): a sweep folder (a row per configuration, its
runs grouped by their overrides without the seed; ``SWEEP@TAG`` tags its rows), a run folder, a score dump, or a
``NAME=RUN[,RUN...]`` group (one run per seed).

The numbers, and which interval each uses:

* every cell: the point estimate (the mean over the row's seeds of each run's metric on its whole test split) and
  the 95% percentile interval of the bootstrap over seeds x test videos (:func:`drive.evaluation.sweeps.
  hierarchical_bootstrap`): seeds drawn with replacement and one stratified draw of the test videos per resample
  that every drawn seed shares, since every run was scored on the same test split and its sampling error does not
  average out over seeds. (A bootstrap over runs alone, as rliable's stratified bootstrap does when each run is a
  task score, would leave that error out.) ``ustring2020`` is re-evaluated per resample
  (``--ustring-resamples``);
* paired differences (``--reference ROW``, repeatable; the first row by default): row minus reference under
  ``corrected``, the same video draws for both and the seeds paired where both rows ran the same ones
  (:func:`~drive.evaluation.sweeps.paired_bootstrap`); P(ahead) is the share of resamples in which the row is
  strictly ahead. Only rows scored on the same test split are paired: a row on another split (another
  fingerprint, :func:`~drive.reporting.runs.split_fingerprint`) says "not paired" and gets no paired columns;
* with ``--rliable`` (the optional ``report`` extra), the run-level view RL reviewers expect: rliable's
  probability of improvement between every row and the reference, over the seeds' video AUCs, beside the paired
  bootstrap (which also resamples the test videos);
* the clip-blind AUC (``auc_clock``: what the scores' shape over time alone earns, 0.5 when the protocol gives a
  clock nothing), the costs (epochs, env steps, minutes per run, from ``results.json``), floors and ceilings
  (``--floor``, ``--ceiling``: each row's position from 0 at the floor to 1 at the ceiling, with a paired
  interval), the random and oracle bounds on the reference row's split (``--bounds``), the per-seed values
  (``--per-seed``).

``--out FILE.md`` writes ``FILE.md``, ``FILE.json``, the forest plot ``FILE_forest.png`` (every row's video AUC
and TTA@FPR10 with its interval) and, where the runs logged their validation metrics, the learning curves
``FILE_curves.png``; an existing one is replaced only with ``--overwrite``. Without ``--out`` the markdown is
printed and nothing is written.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
from pathlib import Path

import numpy as np

from ..evaluation.dumps import DumpError, split_record
from ..evaluation.protocols import evaluate
from ..evaluation.report import BASELINES, baseline_scores
from ..evaluation.sweeps import (RunTables, gap_share, hierarchical_bootstrap, paired_bootstrap, resolution,
                                 seed_band)
from ..fileio import atomic_write_text, output_problems, partial_path, remove_stale
from .runs import TAG_MARK, ReportError, Row, Run, aligned, join_rows, load_rows, parse_inputs

PROTOCOLS = ("corrected", "drive2021", "ustring2020")
COLUMNS = {  # protocol -> (metric, header, format)
    "corrected": (("auc_video", "AUC video", "{:.3f}"), ("tta_fpr10", "TTA@FPR10 s", "{:.3f}"),
                  ("recall_fpr10", "recall@FPR10", "{:.3f}"), ("ap", "AP", "{:.3f}"),
                  ("mtta", "mTTA s, misses 0 s", "{:.3f}"), ("tta_r80", "TTA@R80 s, misses 0 s", "{:.3f}")),
    "drive2021": (("auc_video", "AUC video", "{:.3f}"), ("ap", "AP", "{:.3f}"),
                  ("mtta", "mTTA s, misses left out", "{:.3f}")),
    "ustring2020": (("ap", "AP", "{:.3f}"), ("mtta", "mTTA s", "{:.3f}"), ("tta_r80", "TTA@R80 s", "{:.3f}")),
}
SHORT = {"corrected": "c", "drive2021": "d", "ustring2020": "u"}
HEADLINE = (("auc_video", "video AUC", ""), ("tta_fpr10", "TTA@FPR10", " s"))
ORACLES = tuple(name for name in BASELINES if name.endswith("oracle"))
LABELS = {  # a configuration -> its row's label, and the order rows are listed in
    "experiment=drive_plus": "DRIVE+ (the best combination, experiment=drive_plus)",
    "experiment=drive": "DRIVE (the paper): sac_rae, dynamic fusion",
    "experiment=drive_plus_info": "DRIVE+ with the information reward",
    "experiment=drive_plus_dense": "DRIVE+ with fixation supervision on every annotated frame",
    "experiment=drive_plus_view": "DRIVE+ with the fixation taught by the view's value",
    "experiment=ablation_sl": "sl (supervised losses only)",
    "experiment=drive_td_off": "DRIVE, critic's TD loss off the encoder",
    "experiment=drive_score_sl": "DRIVE, score left to the supervised loss",
    "experiment=drive_bptt": "DRIVE, sequence replay (burn-in 8, BPTT 8)",
    "experiment=drive_parity": "DRIVE, heads updated every step (SL's parity)",
    "experiment=drive_collect": "DRIVE, collection near the evaluated states (noisy)",
    "experiment=drive_privileged": "DRIVE, critic reads label and time to accident",
    "experiment=drive_alpha_heads": "DRIVE, one temperature per head",
    "experiment=drive_td_off_score_sl": "DRIVE, TD off the encoder + score left to the supervised loss",
    "experiment=drive_td_off_score_sl_bptt": "DRIVE, TD off the encoder + score supervised + sequence replay",
    "experiment=ablation_no_rae": "sac_mlp (no RAE encoder)",
    "experiment=ablation_detached_actor": "sac_rae, actor_rl_gradient=false (reference, B2)",
    "experiment=ablation_no_fixation": "sac_rae without fixation loss and reward",
    "experiment=ablation_static_fusion": "sac_rae, static fusion (rho 0.97)",
    "probe.features=bottom_up": "GRU probe, bottom-up state",
    "probe.features=top_down_gt": "GRU probe, top-down state at the drivers' fixation (privileged)",
    "probe.features=kinematics": "GRU probe, kinematics (perfect perception)",
    "baseline=dsa": "DSA-RNN (features)",
    "baseline=adalea": "AdaLEA (features)",
    "baseline=ustring": "UString (features)",
    "baseline=dsta": "DSTA (features)",
    "baseline=dsa_reference": "DSA-RNN as its code (features)",
    "baseline=adalea_reference": "AdaLEA on DSA-RNN's code (features)",
    "baseline=ustring_reference": "UString as its code (features)",
    "baseline=dsta_reference": "DSTA as its code (features)",
}


def label_of(name: str, labels: dict[str, str]) -> str:
    """A row's label: ``--label``'s, else the known configuration's (with its sweep tag), else its name."""
    if name in labels:
        return labels[name]
    base, _, tag = name.partition(f" {TAG_MARK}")
    text = LABELS.get(base, base)
    return f"{text} [{tag}]" if tag else text


# ------------------------------------------------------------------------------------------------------------
# The numbers
# ------------------------------------------------------------------------------------------------------------


def ustring_bootstrap(dumps: list[dict], resamples: int, seed: int) -> dict[str, dict[str, float]]:
    """``ustring2020``'s metrics: the mean over seeds and a percentile interval over seeds x one shared stratified
    video draw per resample, each resample re-evaluated by the protocol itself (it has no resampled tables)."""
    def metrics(dump: dict, picks: np.ndarray) -> dict[str, float]:
        return evaluate([dump["scores"][i] for i in picks], dump["labels"][picks], dump["toas"][picks],
                        dump["fps"][picks], protocol="ustring2020")

    everything = np.arange(len(dumps[0]["labels"]))
    full = [metrics(d, everything) for d in dumps]
    rng = np.random.default_rng(seed)
    classes = [np.flatnonzero(dumps[0]["labels"] == c) for c in (0, 1)]
    sampled: dict[str, list[float]] = {key: [] for key, _, _ in COLUMNS["ustring2020"]}
    for _ in range(resamples):
        chosen = rng.integers(0, len(dumps), len(dumps))
        picks = np.concatenate([rng.choice(c, len(c)) for c in classes])
        values = [metrics(dumps[s], picks) for s in chosen]
        for key in sampled:
            sampled[key].append(float(np.mean([v[key] for v in values])))
    out = {}
    for key, values in sampled.items():
        low, high = float(np.percentile(values, 2.5)), float(np.percentile(values, 97.5))
        out[key] = {"point": float(np.mean([f[key] for f in full])), "ci_low": low, "ci_high": high,
                    "half_width": (high - low) / 2, "n_seeds": len(dumps), "resamples": resamples}
    return out


class Report:
    """The rows, their split-aligned dumps and every number the report shows (computed once, on demand)."""

    def __init__(self, rows: list[Row], protocols: tuple[str, ...], resamples: int, seed: int, videos: str,
                 ustring_resamples: int) -> None:
        self.rows = {row.name: row for row in rows}
        self.protocols, self.resamples, self.seed, self.videos = protocols, resamples, seed, videos
        self.ustring_resamples = ustring_resamples
        orders: dict[str, list[str]] = {}
        for row in rows:  # every run's clips in the order of the first run on its split
            for run in row.runs:
                order = orders.setdefault(run.fingerprint, [str(v) for v in run.dump["video_ids"]])
                run.dump = aligned(run.dump, order)
        self.tables = {name: {p: [RunTables(r.dump, p, r.seed) for r in row.runs]
                              for p in protocols if p != "ustring2020"} for name, row in self.rows.items()}

    def add_bounds(self, split_of: str) -> list[str]:
        """The random and oracle rows on the split of row ``split_of``; returns their names."""
        first = self.rows[split_of].runs[0]
        seeds = max(len(row.runs) for row in self.rows.values())
        added = []
        for name in ("random", *ORACLES):
            try:
                draws = range(seeds) if name == "random" else range(1)
                dumps = [{**first.dump, "scores": baseline_scores(name, first.dump, s)} for s in draws]
            except ValueError:  # the dump does not carry the ground truth this oracle reads
                continue
            key = f"bound: {name}"
            runs = [Run(first.dump_path, None, None, None, d, first.fingerprint) for d in dumps]
            self.rows[key] = Row(key, runs, "bound")
            self.tables[key] = {p: [RunTables(d, p) for d in dumps] for p in self.protocols if p != "ustring2020"}
            added.append(key)
        return added

    def intervals(self) -> dict[str, dict[str, dict]]:
        """{row: {protocol: {metric: interval}}}."""
        if not hasattr(self, "_intervals"):
            out = {}
            for name, row in self.rows.items():
                out[name] = {p: hierarchical_bootstrap(t, self.resamples, self.seed, self.videos)
                             for p, t in self.tables[name].items()}
                if "ustring2020" in self.protocols:
                    out[name]["ustring2020"] = ustring_bootstrap([r.dump for r in row.runs], self.ustring_resamples,
                                                                 self.seed)
            self._intervals = out
        return self._intervals

    def paired(self, reference: str) -> dict[str, dict]:
        """{row: paired_bootstrap(row, reference) under corrected, or {"paired": False, "reason": ...}}."""
        out = {}
        base = self.rows[reference]
        for name, row in self.rows.items():
            if name == reference:
                continue
            if row.fingerprint != base.fingerprint:
                out[name] = {"paired": False, "reason": f"another test split ({row.fingerprint}, the reference's "
                                                         f"{base.fingerprint})"}
                continue
            out[name] = paired_bootstrap(self.tables[name]["corrected"], self.tables[reference]["corrected"],
                                         self.resamples, self.seed, self.videos)
        return out

    def per_seed(self, name: str) -> list[dict]:
        """Each run's metrics on its whole test split (its seed, its folder), per protocol."""
        out = []
        for i, run in enumerate(self.rows[name].runs):
            entry = {"seed": run.seed, "run": str(run.folder or run.dump_path)}
            for p, tables in self.tables[name].items():
                entry[p] = tables[i].full()
            out.append(entry)
        return out

    def clock(self, name: str) -> float:
        """The mean over the row's runs of the clip-blind AUC (corrected's ``auc_clock``)."""
        return float(np.mean([evaluate(r.dump["scores"], r.dump["labels"], r.dump["toas"], r.dump["fps"])["auc_clock"]
                              for r in self.rows[name].runs]))

    def costs(self, name: str) -> dict:
        """Epochs, env steps and wall minutes per run, from the runs' ``results.json`` (None where unrecorded)."""
        results = [r.results for r in self.rows[name].runs if r.results]
        epochs = sorted({len(r.get("history", [])) for r in results})
        steps = [r["history"][-1].get("env_steps") for r in results if r.get("history")]
        minutes = [r["wall_seconds"] / 60 for r in results if r.get("wall_seconds")]
        return {"epochs": epochs or None,
                "env_steps": float(np.mean(steps)) if steps and None not in steps else None,
                "minutes": float(np.median(minutes)) if minutes else None}


# ------------------------------------------------------------------------------------------------------------
# Markdown, JSON and figures
# ------------------------------------------------------------------------------------------------------------


def _cell(stats: dict | None, fmt: str = "{:.3f}") -> str:
    if stats is None:
        return ""
    return f"{fmt.format(stats['point'])} [{fmt.format(stats['ci_low'])}, {fmt.format(stats['ci_high'])}]"


def _signed(result: dict, metric: str) -> str:
    r = result[metric]
    return f"{r['diff']:+.3f} [{r['ci_low']:+.3f}, {r['ci_high']:+.3f}]"


def main_table(report: Report, labels: dict, clocks: dict, costs: dict, splits: dict[str, str]) -> list[str]:
    columns = [(p, m, h, f) for p in report.protocols for m, h, f in COLUMNS[p]]
    split_col = len(splits) > 1
    head = " | ".join(f"{h} ({SHORT[p]})" for p, _, h, _ in columns)
    lines = [f"| system | seeds |{' split |' if split_col else ''} {head} | clip-blind AUC (c) | epochs | env steps | "
             "min/run |", "|---|---|" + ("---|" if split_col else "") + "---|" * (len(columns) + 4)]
    boot = report.intervals()
    for name, row in report.rows.items():
        cells = " | ".join(_cell(boot[name].get(p, {}).get(m), f) for p, m, _, f in columns)
        cost = costs.get(name, {})
        epochs = ", ".join(map(str, cost["epochs"])) if cost.get("epochs") else ""
        steps = f"{cost['env_steps']:,.0f}" if cost.get("env_steps") else ""
        took = f"{cost['minutes']:.1f}" if cost.get("minutes") else ""
        split = f" {splits[row.fingerprint]} |" if split_col else ""
        lines.append(f"| {label_of(name, labels)} | {len(row.runs)} |{split} {cells} | {clocks[name]:.3f} | {epochs} | "
                     f"{steps} | {took} |")
    return lines


def paired_table(report: Report, reference: str, results: dict, labels: dict, rl: dict | None) -> list[str]:
    head = " | ".join(f"{name} difference | P(ahead)" for _, name, _ in HEADLINE)
    extra = " P(improvement), runs (rliable) |" if rl is not None else ""
    lines = [f"| row minus {label_of(reference, labels)} | seeds paired | {head} |{extra}",
             "|---|---|" + "---|---|" * len(HEADLINE) + ("---|" if rl is not None else "")]
    for name, result in results.items():
        if not result.get("paired", True) and "reason" in result:
            lines.append(f"| {label_of(name, labels)} | not paired: {result['reason']} |" + " |" * (2 * len(HEADLINE))
                         + (" |" if rl is not None else ""))
            continue
        cells = " | ".join(f"{_signed(result, m)} | {result[m]['p_a_better']:.3f}" for m, _, _ in HEADLINE)
        more = f" {rl[name]:.3f} |" if rl is not None and name in rl else (" |" if rl is not None else "")
        lines.append(f"| {label_of(name, labels)} | {'yes' if result['auc_video']['paired'] else 'no'} | {cells} |"
                     f"{more}")
    return lines


def rliable_improvement(report: Report, reference: str) -> dict[str, float]:
    """rliable's probability of improvement of each row over ``reference`` from the seeds' video AUCs (each run one
    score on the one task, the test split); rows on another split are left out."""
    try:
        from rliable import metrics
    except ImportError:
        raise ReportError("--rliable needs the rliable package: pip install -e '.[report]'") from None
    base = np.array([[t.full()["auc_video"]] for t in report.tables[reference]["corrected"]])
    out = {}
    for name, row in report.rows.items():
        if name == reference or row.fingerprint != report.rows[reference].fingerprint:
            continue
        mine = np.array([[t.full()["auc_video"]] for t in report.tables[name]["corrected"]])
        out[name] = float(metrics.probability_of_improvement(mine, base))
    return out


def positions(report: Report, floor: str, ceiling: str, labels: dict) -> tuple[list[str], dict]:
    """Each row's position between the floor and the ceiling, 0 at one and 1 at the other. Where the row, the floor
    and the ceiling ran the same seeds on one split, with its paired interval over seeds x test videos and the
    margin over half the gap (:func:`drive.evaluation.sweeps.gap_share`): the share of the gap the row recovers;
    else the point alone."""
    boot = report.intervals()
    lines = [f"Position between the floor ({label_of(floor, labels)}) and the ceiling ({label_of(ceiling, labels)}), "
             "0 at the floor and 1 at the ceiling (corrected): the share of the gap between them that each row "
             "recovers, with its paired interval over seeds x test videos where the three rows ran the same seeds "
             "on one split; \"beyond half\" is P(row − floor > half the gap) over the same draws:", "",
             "| row | video AUC | beyond half | TTA@FPR10 | beyond half |", "|---|---|---|---|---|"]
    out = {}
    fingerprints = {report.rows[floor].fingerprint, report.rows[ceiling].fingerprint}
    for name in report.rows:
        shares = None
        if len(fingerprints) == 1 and report.rows[name].fingerprint in fingerprints:
            try:
                shares = gap_share(report.tables[name]["corrected"], report.tables[floor]["corrected"],
                                   report.tables[ceiling]["corrected"], report.resamples, report.seed, report.videos)
            except ValueError:  # other seeds: the point alone
                shares = None
        entry, cells = {}, []
        for metric, _, _ in HEADLINE:
            low, high = boot[floor]["corrected"][metric]["point"], boot[ceiling]["corrected"][metric]["point"]
            point = boot[name]["corrected"][metric]["point"]
            value = None if high == low else (point - low) / (high - low)
            entry[metric] = value
            if shares is not None and value is not None:
                got = shares[metric]
                entry[f"{metric}_interval"] = [got["ci_low"], got["ci_high"]]
                entry[f"{metric}_half_margin"] = [got["margin"], got["margin_low"], got["margin_high"]]
                entry[f"{metric}_p_beyond_half"] = got["p_margin"]
                cells += [f"{value:.2f} [{got['ci_low']:.2f}, {got['ci_high']:.2f}]", f"{got['p_margin']:.3f}"]
            else:
                cells += ["" if value is None else f"{value:.2f}", ""]
        out[name] = entry
        lines.append(f"| {label_of(name, labels)} | " + " | ".join(cells) + " |")
    return lines, out


def per_seed_lines(report: Report, labels: dict) -> list[str]:
    columns = [(p, m, h) for p in report.protocols if p != "ustring2020" for m, h, _ in COLUMNS[p]]
    lines = ["<details><summary>Per seed: each run's metrics on the whole test split</summary>", "",
             "| system | seed | " + " | ".join(f"{h} ({SHORT[p]})" for p, _, h in columns) + " | run |",
             "|---|---|" + "---|" * (len(columns) + 1)]
    for name in report.rows:
        if name.startswith("bound: "):
            continue
        for entry in report.per_seed(name):
            cells = " | ".join(f"{entry[p][m]:.3f}" for p, m, _ in columns)
            lines.append(f"| {label_of(name, labels)} | {entry['seed'] if entry['seed'] is not None else ''} | "
                         f"{cells} | `{entry['run']}` |")
    return lines + ["", "</details>"]


def spread_lines(report: Report, labels: dict, threshold: float = 0.5) -> list[str]:
    """What each row's test scores look like, as the mean over its seeds: the range of the scores over every test
    step (near 0: a policy that says the same thing everywhere), the share of steps at or above the alarm
    threshold, and the shares of positive and negative clips with at least one such step."""
    lines = [f"| system | seeds | score range | steps >= {threshold} | positives alarmed | negatives alarmed |",
             "|---|---|---|---|---|---|"]
    for name, row in report.rows.items():
        ranges, steps, alarmed_pos, alarmed_neg = [], [], [], []
        for run in row.runs:
            clips = [np.asarray(x, dtype=float) for x in run.dump["scores"]]
            every = np.concatenate(clips)
            labels_ = np.asarray(run.dump["labels"])
            alarmed = np.array([bool(np.any(c >= threshold)) for c in clips])
            ranges.append(every.max() - every.min())
            steps.append(np.mean(every >= threshold))
            alarmed_pos.append(alarmed[labels_ == 1].mean())
            alarmed_neg.append(alarmed[labels_ == 0].mean())
        lines.append(f"| {label_of(name, labels)} | {len(row.runs)} | {np.mean(ranges):.4f} | {np.mean(steps):.2f} | "
                     f"{np.mean(alarmed_pos):.2f} | {np.mean(alarmed_neg):.2f} |")
    return lines


def validation_lines(report: Report, labels: dict) -> tuple[list[str], dict]:
    """Each row's validation metrics at its runs' chosen epochs (``results.json``'s ``val``): the mean and the
    95% Student's t interval over seeds (no score dump is kept for validation, so no bootstrap over videos)."""
    from ..evaluation.sweeps import summarize

    out = {}
    for name, row in report.rows.items():
        records = [r.results["val"] for r in row.runs if r.results and isinstance(r.results.get("val"), dict)]
        if records:
            out[name] = summarize(records)
    metrics = [m for m, _, _ in COLUMNS["corrected"] if any(m in v for v in out.values())]
    lines = ["Validation, at each run's chosen epoch: the mean over seeds [95% Student's t interval over seeds].", "",
             "| system | seeds | " + " | ".join(metrics) + " |", "|---|---|" + "---|" * len(metrics)]
    for name, stats in out.items():
        cells = []
        for m in metrics:
            s = stats.get(m)
            cells.append("" if s is None else f"{s['mean']:.3f}" if s["n"] == 1 else
                         f"{s['mean']:.3f} [{s['ci_low']:.3f}, {s['ci_high']:.3f}]")
        n = max(s["n"] for s in stats.values())
        lines.append(f"| {label_of(name, labels)} | {n} | " + " | ".join(cells) + " |")
    return lines, out


EXPLANATION = (  # (key without the explain_ prefix, header, format)
    ("fixation_distance", "fixation distance (normalised)", "{:.3f}"), ("fixation_distance_px", "(px)", "{:.1f}"),
    ("sim", "SIM", "{:.3f}"), ("cc", "CC", "{:.3f}"), ("kld", "KL", "{:.3f}"), ("nss", "NSS", "{:.2f}"),
    ("hazard_hit_rate", "hazard hit rate", "{:.3f}"), ("hazard_first_hit_lead", "first-hit lead s", "{:.2f}"),
    ("hazard_attention_mass", "mass on hazard", "{:.3f}"), ("hazard_box_share", "hazard box share", "{:.3f}"),
    ("near_miss_hit_rate", "near-miss hit rate", "{:.3f}"),
)


def explanation_lines(report: Report, labels: dict) -> tuple[list[str], dict]:
    """Where each row looks, from its dumps (``drive.evaluation.explanation``): the mean over its seeds of each
    run's explanation metric on the test split, [the range over seeds]; rows whose dumps hold none are left out."""
    from ..evaluation.explanation import PREFIX, explanation_metrics

    out = {}
    for name, row in report.rows.items():
        if name.startswith("bound: "):
            continue
        per_run = [explanation_metrics(r.dump) for r in row.runs]
        keys = sorted(set.intersection(*(set(m) for m in per_run))) if per_run else []
        values = {k: [m[k] for m in per_run] for k in keys if not k.endswith(("_videos", "_frames", "_clips"))}
        if any(k.removeprefix(PREFIX) != "fixation_distance_px" for k in values):
            out[name] = {k: {"mean": float(np.mean(v)), "min": float(np.min(v)), "max": float(np.max(v))}
                         for k, v in values.items()}
    columns = [(k, h, f) for k, h, f in EXPLANATION if any(PREFIX + k in v for v in out.values())]
    if not out:
        return [], {}
    lines = ["Where each row looks (test split; `drive.evaluation.explanation.describe()` defines each): the mean over "
             "seeds of each run's value [its range over seeds].", "",
             "| system | seeds | " + " | ".join(h for _, h, _ in columns) + " |", "|---|---|" + "---|" * len(columns)]
    for name, stats in out.items():
        cells = []
        for key, _, fmt in columns:
            v = stats.get(PREFIX + key)
            cells.append("" if v is None else fmt.format(v["mean"]) if v["min"] == v["max"] else
                         f"{fmt.format(v['mean'])} [{fmt.format(v['min'])}, {fmt.format(v['max'])}]")
        lines.append(f"| {label_of(name, labels)} | {len(report.rows[name].runs)} | " + " | ".join(cells) + " |")
    return lines, out


def hazard_curves(dumps: list[dict], horizon: int | None = None) -> dict[str, np.ndarray] | None:
    """Where the runs of a row look as the accident nears, from their dumps: for every positive whose hazard the
    dump records, per frame k before its accident (``steps`` = toa - k, 1 the frame before), the distance in pixels
    from the fixation that looked at frame k (``fixations[k - 1]``) to the hazard's box of frame k (0 inside it)
    and the fused map's share in that box (``target_mass``), NaN where the hazard is not in view. Returns, per
    number of steps before the accident (1 .. the longest lead), the mean over the clips and runs that have the
    frame (``distance``, ``mass``), 95% normal intervals of those means (``*_low``, ``*_high``), the count
    (``n``) and ``seconds`` (the steps over the clips' frame rate, their median); None when no dump records a
    hazard."""
    rows = []  # (steps before the accident, distance, mass, fps)
    for dump in dumps:
        if "target_boxes" not in dump or "target_roles" not in dump:
            continue
        for i in np.flatnonzero((np.asarray(dump["labels"]) == 1) & (np.asarray(dump["target_roles"]) == 1)):
            toa, fps = int(dump["toas"][i]), float(dump["fps"][i])
            boxes, fixations = np.asarray(dump["target_boxes"][i], float), np.asarray(dump["fixations"][i], float)
            mass = np.asarray(dump["target_mass"][i], float) if "target_mass" in dump else np.full(len(boxes), np.nan)
            for k in range(1, min(toa, len(boxes))):
                x, y = fixations[k - 1]
                x1, y1, x2, y2 = boxes[k]
                if np.isnan(x1) or np.isnan(x):
                    continue
                rows.append((toa - k, float(np.hypot(max(x1 - x, x - x2, 0.0), max(y1 - y, y - y2, 0.0))),
                             mass[k], fps))
    if not rows:
        return None
    table = np.array(rows)
    steps = np.arange(1, int(table[:, 0].max()) + 1 if horizon is None else horizon + 1)
    out = {"steps": steps, "seconds": steps / np.median(table[:, 3]), "n": np.zeros(len(steps), int)}
    for key, column in (("distance", 1), ("mass", 2)):
        means, low, high = (np.full(len(steps), np.nan) for _ in range(3))
        for j, step in enumerate(steps):
            values = table[table[:, 0] == step, column]
            values = values[~np.isnan(values)]
            out["n"][j] = max(out["n"][j], len(values))
            if len(values):
                half = 1.96 * values.std(ddof=1) / np.sqrt(len(values)) if len(values) > 1 else 0.0
                means[j], low[j], high[j] = values.mean(), values.mean() - half, values.mean() + half
        out[key], out[f"{key}_low"], out[f"{key}_high"] = means, low, high
    return out


def hazard_plot(report: Report, labels: dict, path: Path) -> bool:
    """Per row, the fixation's distance to the hazard and the fused map's share on it against the time to the
    accident (:func:`hazard_curves`: the mean over the test positives, a 95% band); False when no row's dumps
    record a hazard."""
    curves = {n: c for n, row in report.rows.items() if not n.startswith("bound: ")
              for c in [hazard_curves([r.dump for r in row.runs])] if c is not None}
    if not curves:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(12, 4.4 + 0.17 * len(curves)))
    for name, c in curves.items():
        keep = c["n"] >= 5  # a step only a handful of clips reach says little
        for ax, key in zip(axes, ("distance", "mass"), strict=True):
            ax.plot(c["seconds"][keep], c[key][keep], label=label_of(name, labels))
            ax.fill_between(c["seconds"][keep], c[f"{key}_low"][keep], c[f"{key}_high"][keep], alpha=0.15)
    for ax in axes:
        ax.invert_xaxis()
        ax.set(xlabel="time to the accident (s)")
    axes[0].set(ylabel="fixation's distance to the hazard's box (px)", title="where the fixation lands")
    axes[1].set(ylabel="fused map's share in the hazard's box", title="attention on the hazard")
    handles, names = axes[0].get_legend_handles_labels()
    figure.legend(handles, names, fontsize=7, loc="lower center", ncol=2, frameon=False)
    figure.tight_layout(rect=(0, min(0.5, 0.06 * (len(names) + 1) / 2), 1, 1))
    _save(figure, path)
    return True


def _save(figure, path: Path, tight: bool = False) -> None:
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = partial_path(path)
    figure.savefig(tmp, dpi=110, bbox_inches="tight" if tight else None)
    plt.close(figure)
    os.replace(tmp, path)


def forest_plot(report: Report, labels: dict, path: Path) -> None:
    """Every row's video AUC and TTA@FPR10 (corrected): the point estimate and its interval, one line a row."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    boot = report.intervals()
    names = list(report.rows)
    figure, axes = plt.subplots(1, 2, figsize=(12, 1.2 + 0.32 * len(names)), sharey=True)
    y = np.arange(len(names))[::-1]
    for ax, (metric, title, unit) in zip(axes, HEADLINE, strict=True):
        stats = [boot[n]["corrected"][metric] for n in names]
        points = np.array([s["point"] for s in stats])
        errors = np.array([[s["point"] - s["ci_low"] for s in stats], [s["ci_high"] - s["point"] for s in stats]])
        ax.errorbar(points, y, xerr=errors, fmt="o", capsize=3)
        ax.set(xlabel=f"{title}{unit} (corrected), 95% interval over seeds × test videos")
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, [label_of(n, labels) for n in names], fontsize=8)
    _save(figure, path, tight=True)  # the labels' width decides the left margin


def learning_curves(report: Report, labels: dict, path: Path) -> bool:
    """Validation video AUC and TTA@FPR10 (mTTA where a run did not log it) per epoch: the mean over seeds and a
    95% band of that mean over seed resamples, one line per row whose runs logged them; False if none did."""
    logged = {n: [r.results for r in row.runs] for n, row in report.rows.items()
              if row.runs and all(r.results and r.results.get("history") for r in row.runs)}
    if not logged:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    every = [h for runs in logged.values() for r in runs for h in r["history"]]
    lead = "tta_fpr10" if all("tta_fpr10" in h.get("val", {}) for h in every) else "mtta"
    figure, axes = plt.subplots(1, 2, figsize=(12, 4.2 + 0.17 * len(logged)))
    for name, runs in logged.items():
        epochs = min(len(r["history"]) for r in runs)
        for ax, metric in zip(axes, ("auc_video", lead), strict=True):
            values = np.array([[h["val"].get(metric, np.nan) for h in r["history"][:epochs]] for r in runs])
            x = np.arange(1, epochs + 1)
            low, high = seed_band(values, report.resamples, report.seed)
            ax.plot(x, np.nanmean(values, axis=0), marker="o", label=label_of(name, labels))
            ax.fill_between(x, low, high, alpha=0.15)
    for ax in axes:
        ax.xaxis.get_major_locator().set_params(integer=True)
    axes[0].set(xlabel="epoch", ylabel="validation AUC (videos)", title="validation AUC, corrected", ylim=(0, 1))
    axes[1].set(xlabel="epoch", ylabel=f"validation {'TTA@FPR10' if lead == 'tta_fpr10' else 'mTTA'} (s)",
                title=f"validation {'TTA@FPR10' if lead == 'tta_fpr10' else 'mTTA'}, corrected")
    handles, names = axes[0].get_legend_handles_labels()
    figure.legend(handles, names, fontsize=7, loc="lower center", ncol=3, frameon=False)
    figure.tight_layout(rect=(0, min(0.5, 0.05 * (len(names) + 2) / 3 * 4.2 / (4.2 + 0.17 * len(logged))), 1, 1))
    _save(figure, path)
    return True


def provenance(report: Report, labels: dict) -> tuple[list[str], list[str]]:
    """(the data the runs read, one line per row: how its runs were made), from their own records."""
    data, lines = [], []
    for name, row in report.rows.items():
        if name.startswith("bound: "):
            continue
        commands = sorted({(r.record.get("launches") or [{}])[0].get("command") or "" for r in row.runs} - {""})
        roots = sorted({str((r.config.get("data") or {}).get("root")) for r in row.runs if r.config.get("data")})
        data += [root for root in roots if root not in data]
        codes = sorted({str((r.results or {}).get("code_version")) for r in row.runs if r.results} - {"None"})
        made = "; ".join(f"`{c}`" for c in commands) or "(no run.json: made before runs recorded their command)"
        lines.append(f"- {label_of(name, labels)}: {made}" + (f" on `{', '.join(roots)}`" if roots else "")
                     + (f", code {', '.join(codes)}" if codes else ""))
    return data, lines


# ------------------------------------------------------------------------------------------------------------
# The command
# ------------------------------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="drive-report", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="drive-report diagnose RUN [--checkpoint NAME]: why one drive-train run "
                                            "learns what it learns (drive-report diagnose --help).")
    parser.add_argument("inputs", nargs="+", metavar="INPUT",
                        help="a sweep folder (SWEEP[@TAG]), a run folder, a score dump, or NAME=RUN[,RUN...]")
    parser.add_argument("--reference", action="append", default=None, metavar="ROW",
                        help="pair every row with this row (repeatable; default: the first row)")
    parser.add_argument("--floor", default=None, metavar="ROW")
    parser.add_argument("--ceiling", default=None, metavar="ROW")
    parser.add_argument("--bounds", action="store_true", help="add the random and oracle rows (reference's split)")
    parser.add_argument("--protocols", default="corrected,drive2021",
                        help=f"comma-separated, of {', '.join(PROTOCOLS)} (default corrected,drive2021; corrected "
                             "is always included: the paired columns use it)")
    parser.add_argument("--per-seed", action="store_true", help="add each run's own metrics (a collapsible table)")
    parser.add_argument("--spread", action="store_true",
                        help="add each row's score range and alarm shares (a policy that collapsed to one score shows)")
    parser.add_argument("--val", action="store_true",
                        help="add each row's validation metrics at its chosen epochs (Student's t over seeds)")
    parser.add_argument("--rliable", action="store_true",
                        help="add rliable's probability of improvement over the reference (optional extra 'report')")
    parser.add_argument("--join", nargs=2, action="append", default=[], metavar=("SOURCE", "TARGET"),
                        help="SOURCE's runs join TARGET's row (one configuration under two names; their agent and "
                             "env settings must agree)")
    parser.add_argument("--label", action="append", default=[], metavar="ROW=TEXT", help="a row's label")
    parser.add_argument("--title", default=None, help="the report's title (default: from the runs' data)")
    parser.add_argument("--resamples", type=int, default=1000, help="bootstrap resamples (default 1000)")
    parser.add_argument("--ustring-resamples", type=int, default=200,
                        help="resamples of ustring2020, which is re-evaluated each time (default 200)")
    parser.add_argument("--bootstrap-seed", type=int, default=0)
    parser.add_argument("--videos", choices=("shared", "per_seed"), default="shared",
                        help="one test-video draw per resample for every seed (default), or one per drawn seed")
    parser.add_argument("--out", type=Path, default=None,
                        help="FILE.md: also write FILE.json, FILE_forest.png and FILE_curves.png beside it")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out and its companions")
    return parser


def outputs(out: Path) -> dict[str, Path]:
    return {"markdown": out, "json": out.with_suffix(".json"),
            "forest": out.with_name(f"{out.stem}_forest.png"), "curves": out.with_name(f"{out.stem}_curves.png"),
            "hazard": out.with_name(f"{out.stem}_hazard.png")}


def run(args: argparse.Namespace, argv: list[str]) -> tuple[str, dict]:
    protocols = tuple(dict.fromkeys(["corrected", *(p.strip() for p in args.protocols.split(",") if p.strip())]))
    unknown = [p for p in protocols if p not in PROTOCOLS]
    if unknown:
        raise ReportError(f"--protocols: unknown {', '.join(unknown)}; choose from {', '.join(PROTOCOLS)}")
    labels = {}
    for given in args.label:
        row, sep, text = given.rpartition("=")
        if not sep or not row:
            raise ReportError(f"--label {given!r}: expected ROW=TEXT")
        labels[row] = text
    rows = parse_inputs(args.inputs)
    load_rows(rows, protocols, warn=lambda line: print(f"warning: {line}", file=sys.stderr))
    rows = join_rows(rows, [tuple(j) for j in args.join])
    order = sorted(range(len(rows)), key=lambda i: (rows[i].name.split(f" {TAG_MARK}")[0] not in LABELS,
                                                    list(LABELS).index(rows[i].name.split(f" {TAG_MARK}")[0])
                                                    if rows[i].name.split(f" {TAG_MARK}")[0] in LABELS else i))
    rows = [rows[i] for i in order]
    names = [row.name for row in rows]
    for name in labels:
        if name not in names:
            raise ReportError(f"--label {name!r}: not a row; the rows are: {', '.join(names)}")
    by_label = {label_of(n, labels): n for n in names}

    def row_named(role: str, given: str | None) -> str | None:  # a row's name or its label
        if given is None or given in names:
            return given
        if given in by_label:
            return by_label[given]
        raise ReportError(f"--{role} {given!r} is not a row; the rows are: {', '.join(names)}")

    references = [row_named("reference", r) for r in args.reference] if args.reference else [names[0]]
    args.floor, args.ceiling = row_named("floor", args.floor), row_named("ceiling", args.ceiling)
    if (args.floor is None) != (args.ceiling is None):
        raise ReportError("--floor and --ceiling go together (a position needs both ends)")
    report = Report(rows, protocols, args.resamples, args.bootstrap_seed, args.videos, args.ustring_resamples)
    configs = [row.name for row in rows]
    bounds = report.add_bounds(references[0]) if args.bounds else []
    splits = {}
    for row in report.rows.values():
        splits.setdefault(row.fingerprint, f"split {len(splits) + 1}")
    boot = report.intervals()
    clocks = {name: report.clock(name) for name in report.rows}
    costs = {name: report.costs(name) for name in configs}
    data, made = provenance(report, labels)
    title = args.title or (f"Report: {len(configs)} rows on {', '.join(f'`{d}`' for d in data)}" if data else
                           f"Report: {len(configs)} rows")
    split_lines = []
    for fingerprint, tag in splits.items():
        first = next(r for r in report.rows.values() if r.fingerprint == fingerprint).runs[0]
        record = split_record(first.dump)
        members = [label_of(n, labels) for n, r in report.rows.items() if r.fingerprint == fingerprint]
        split_lines.append(f"- {tag} (fingerprint `{fingerprint}`): {record['clips']} clips, {record['positives']} "
                           f"accidents" + (f"; rows: {', '.join(members)}" if len(splits) > 1 else ""))
    lines = [f"# {title}", "",
             "Generated by `drive-report`; do not edit (regenerate it with the command at the end).", "",
             "Test split" + ("s" if len(splits) > 1 else "") + " (rows are paired only on the same one: every clip's "
             "video id, label, accident step and frame rate):", "", *split_lines, "",
             "Cells: the point estimate (the mean over seeds of each run's metric on its whole test split) and "
             f"[the 95% percentile interval] of a bootstrap over seeds × test videos ({args.resamples} resamples, seed "
             f"{args.bootstrap_seed}; " + ("one stratified draw of the test videos per resample, shared by every drawn "
                                            "seed" if args.videos == "shared" else "a video draw per drawn seed")
             + "; `drive.evaluation.sweeps.hierarchical_bootstrap`), so an interval stays inside the metric's range. "
             + ", ".join(f"({SHORT[p]}) `{p}`" for p in protocols) + " (see `drive.evaluation.protocols.describe`). "
             "Clip-blind AUC: the video AUC of the scores replaced at every step by their mean over the clips "
             "(`auc_clock`, 0.5 when a clock earns nothing). epochs, env steps and min/run: from each run's "
             "results.json (env steps: training transitions; minutes: the median run).", "",
             *main_table(report, labels, clocks, costs, splits), ""]
    paths = outputs(args.out) if args.out is not None else None
    curves = hazard = False
    rel = (lambda p: os.path.relpath(p, args.out.parent)) if paths is not None else None
    if paths is not None:  # each figure beside the table it draws
        forest_plot(report, labels, paths["forest"])
        curves = learning_curves(report, labels, paths["curves"])
        hazard = hazard_plot(report, labels, paths["hazard"])
        lines += [f"![forest plot: every row's video AUC and TTA@FPR10]({rel(paths['forest'])})", "",
                  "Every row's video AUC and TTA@FPR10 with its interval, as in the table.", ""]
    paired_json = {}
    for reference in references:
        results = report.paired(reference)
        rl = rliable_improvement(report, reference) if args.rliable else None
        paired_json[reference] = {**results, **({"rliable_p_improvement": rl} if rl is not None else {})}
        lines += [f"## Paired against {label_of(reference, labels)}", "",
                  "Each row minus the reference (corrected): the difference of the point estimates [its 95% "
                  "paired-bootstrap interval: the same test videos for both in every resample, the seeds paired "
                  "where both rows ran the same ones] and P(ahead), the share of resamples in which the row is "
                  "strictly ahead." + (" P(improvement): rliable's probability that a run of the row has a higher "
                                       "video AUC than a run of the reference, over the seeds alone (the test "
                                       "split held fixed)." if rl is not None else ""), "",
                  *paired_table(report, reference, results, labels, rl), ""]
    same_split = {n: report.tables[n]["corrected"] for n in configs
                  if report.rows[n].fingerprint == report.rows[references[0]].fingerprint}
    resolved = resolution(same_split, args.resamples, args.bootstrap_seed, args.videos) if len(same_split) > 1 else {}
    if resolved:
        parts = [f"{name} {resolved[m]['median']:.3f}{unit} (pairs {resolved[m]['min']:.3f}–{resolved[m]['max']:.3f}"
                 f"{unit})" for m, name, unit in HEADLINE]
        lines += [f"Smallest difference these rows resolve: {' and '.join(parts)}: the median over the "
                  f"{resolved['auc_video']['pairs']} pairs of rows on one split of the half-width of their paired "
                  "interval.", ""]
    position_json = None
    if args.floor is not None:
        position_lines, position_json = positions(report, args.floor, args.ceiling, labels)
        lines += [*position_lines, ""]
    explain_lines, explanation = explanation_lines(report, labels)
    if explain_lines:
        lines += ["## Where the agents look", "", *explain_lines, ""]
    if hazard:
        lines += [f"![where the fixation lands and the attention on the hazard, against the time to the accident]"
                  f"({rel(paths['hazard'])})", "",
                  "Per row, over the test positives whose hazard is in view: the fixation's distance to the "
                  "hazard's box (0 inside it) and the fused map's share in the box, against the time to the "
                  "accident; the mean over clips and seeds, with a 95% band (steps fewer than 5 clips reach are "
                  "left out).", ""]
    validation = None
    if args.val:
        val_lines, validation = validation_lines(report, labels)
        lines += ["## Validation", "", *val_lines, ""]
    if args.spread:
        lines += ["## Score spread", "", *spread_lines(report, labels), ""]
    if args.per_seed:
        lines += ["## Per seed", "", *per_seed_lines(report, labels), ""]
    if curves:
        lines += ["## Learning curves", "", f"![learning curves: validation metrics per epoch]({rel(paths['curves'])})",
                  "", "Bands: the 95% percentile interval of the mean over seeds (seeds resampled).", ""]
    lines += ["## How these runs were made", "", *made, "", "## Regenerate this report", "", "```bash",
              shlex.join(["drive-report", *argv]), "```", ""]
    summary = {"title": title, "command": shlex.join(["drive-report", *argv]), "protocols": list(protocols),
               "resamples": args.resamples, "bootstrap_seed": args.bootstrap_seed, "videos": args.videos,
               "splits": {fp: split_record(next(r for r in report.rows.values() if r.fingerprint == fp).runs[0].dump)
                          for fp in splits},
               "rows": {name: {"label": label_of(name, labels), "source": row.source, "split": row.fingerprint,
                               "seeds": [r.seed for r in row.runs], "runs": [str(r.folder or r.dump_path)
                                                                             for r in row.runs],
                               "metrics": boot[name], "clip_blind_auc": clocks[name], "costs": costs.get(name),
                               "per_seed": report.per_seed(name)} for name, row in report.rows.items()},
               "bounds": bounds, "paired": paired_json, "validation": validation, "explanation": explanation,
               "positions": position_json,
               "resolution": resolved,
               "figures": {"forest": paths is not None, "curves": curves, "hazard": hazard}}
    return "\n".join(lines), summary


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_intermixed_args(argv)  # inputs may follow the options
    if args.resamples < 1:
        parser.error(f"--resamples {args.resamples}: the bootstrap needs at least 1 resample")
    if args.ustring_resamples < 1:
        parser.error(f"--ustring-resamples {args.ustring_resamples}: the bootstrap needs at least 1 resample")
    if args.out is not None:
        if args.out.suffix != ".md":
            parser.error(f"--out {args.out}: give a markdown file (FILE.md); its companions go beside it")
        names = [p.name for p in outputs(args.out).values()]
        problems = output_problems(args.out.parent, names, args.overwrite, what="--out")
        if problems:
            print(f"error: {problems[0].replace('--out ' + str(args.out.parent), f'--out {args.out}: its folder')}",
                  file=sys.stderr)
            return 2
    try:
        text, summary = run(args, argv)
    except (ReportError, DumpError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(text)
    if args.out is not None:
        paths = outputs(args.out)
        for figure in ("curves", "hazard"):
            if not summary["figures"][figure]:  # an earlier report's figure is not this one's
                remove_stale(args.out.parent, [paths[figure].name])
        atomic_write_text(paths["json"], json.dumps(summary, indent=2, default=float))
        atomic_write_text(paths["markdown"], text + "\n")
        written = [p for p in paths.values() if p.exists()]
        print(f"written: {', '.join(map(str, written))}")
    return 0
