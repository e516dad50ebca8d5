"""``drive-report fusion RUN``: the paper's fusion analysis of one trained agent (DRIVE's ``main_test_RLsaliency``).

The agent of one checkpoint of a ``drive-train`` run (``checkpoints/best.pt`` unless ``--checkpoint`` names
another) plays a split (the test split, or ``--split validation``; ``--max-clips N`` evenly spaced clips) once
per fusion setting, nothing retrained:

* static fusion, ``S = (1 - rho) S_bu + rho S_td`` with a fixed rho, at each value of ``--rho``;
* dynamic fusion, rho = min(score, margin) from the agent's last accident score, at each value of ``--margins``;

both 0, 0.1, ..., 1 by default. The run's own setting (``env.fusion``, ``env.rho``, ``env.fusion_margin`` of its
config) is marked, and added to its mode's values when they lack it. The agent acts on the fused state, so a
setting changes what it sees, where it looks and what it scores: every setting is a play of its own, scored as
``drive-train`` scores its test (deterministic actions, :func:`drive.training.rl.score`) under the ``corrected``
protocol, with the explanation metrics of the played split (:mod:`drive.evaluation.explanation`: SIM, CC, KL and
NSS of the fused map against the ground-truth attention maps, per frame, then the mean over frames).

Writes ``FILE.md`` (the table), ``FILE.json`` (every setting's numbers and seconds) and ``FILE.png`` (each metric
against rho and against the margin, the run's own setting marked), ``--out`` by default ``RUN/fusion.md`` (written
only while no other process holds the run's folder: its lock is taken for the analysis, so a run still training
or resuming there is named and left alone); an existing output is replaced only with ``--overwrite``. A folder
that is no ``drive-train`` run, a missing or damaged checkpoint, a split without attention maps or of one class
only: one ``error:`` line naming it, exit status 2. ::

    drive-report fusion RUN_DIR [--checkpoint best.pt|agent_epoch_NNN.pt|PATH] [--split test|validation]
                                [--max-clips N] [--rho 0,0.5,1] [--margins 0,0.5,1] [--out FILE.md] [--overwrite]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from ..data import open_split
from ..data.errors import DatasetError
from ..env import make_observer
from ..fileio import CheckpointError, atomic_write_text, output_problems, partial_path
from ..runs.workspace import limit_clips
from ..seeding import seed_everything
from ..vision.attention import BottomUpCache
from ..vision.saliency.config import SaliencyModelConfig, build_model
from .agent_run import DEFAULT_CHECKPOINT, agent_checkpoint, check_agent_run

PROTOCOL = "corrected"
GRID = tuple(round(0.1 * i, 1) for i in range(11))
MODES = {"static": "rho", "dynamic": "fusion_margin"}
#: The metrics reported per setting: (key in the scored metrics, column header, format, larger is better).
METRICS = (("explain_sim", "SIM", "{:.3f}", True), ("explain_cc", "CC", "{:.3f}", True),
           ("explain_kld", "KL", "{:.3f}", False), ("explain_nss", "NSS", "{:.3f}", True),
           ("auc_video", "video AUC", "{:.3f}", True), ("tta_fpr10", "TTA@FPR10 s", "{:.2f}", True))
#: Kept in the JSON beside them.
CACHE_MB = 2048
EXTRA = ("recall_fpr10", "ap", "explain_saliency_frames", "explain_fixation_distance", "mean_reward")


class FusionError(Exception):
    """What stops the analysis before it starts, in one line naming the file."""


# --------------------------------------------------------------------------------------------------------------
# The run
# --------------------------------------------------------------------------------------------------------------


READS = "an agent acting on the fused state"


def check_run_folder(run_dir: Path) -> None:
    """Refuse what is no drive-train run folder, naming it and, where it is another app's, that app."""
    check_agent_run(run_dir, "fusion", READS, FusionError)


def load_run(run_dir: Path, choice: str = DEFAULT_CHECKPOINT):
    """(config, checkpoint path, its label, payload) of the chosen checkpoint of a drive-train run; the config is
    the checkpoint's own, with the saliency network its env used. Raises :class:`FusionError`."""
    cfg, path, label, payload = agent_checkpoint(Path(run_dir), choice, "fusion", READS, FusionError)
    if cfg.algo.name != "sac_drive":
        raise FusionError(f"{path}: algo.name={cfg.algo.name}; fusion reads DRIVE's agent (algo.name=sac_drive)")
    if not Path(cfg.saliency.checkpoint).is_file():
        raise FusionError(f"{cfg.saliency.checkpoint}: no such saliency checkpoint (the network {path} was trained "
                          "with)")
    return cfg, path, label, payload


def restore_agent(cfg, payload: dict):
    """The checkpoint's agent, on the CPU."""
    from ..agent import build_agent

    agent = build_agent(cfg.agent, payload["state_dim"], -np.ones(3), np.ones(3))
    agent.restore(payload["agent"])
    return agent


def open_played_split(cfg, split: str, max_clips: int | None):
    """The split as the run's test reads it (with its attention maps), at most ``max_clips`` clips evenly spaced;
    raises :class:`FusionError` when it has no attention maps."""
    import torch

    name = cfg.data.test_split if split == "test" else cfg.data.val_split
    if not name:
        raise FusionError(f"{cfg.data.root}: the run's data has no {split} split (data.{split}_split is unset)")
    dataset = limit_clips(open_split(cfg.data, name), max_clips)
    if len(dataset) == 0:
        raise FusionError(f"{cfg.data.root}: its {name} split holds no clip")
    full, picks = (dataset.dataset, dataset.indices) if isinstance(dataset, torch.utils.data.Subset) else (
        dataset, range(len(dataset)))
    labels = {full.records[i].label for i in picks}
    if len(labels) < 2:  # the metrics need both classes: refused before any clip is played
        which = "accidents" if labels == {1} else "normal clips"
        raise FusionError(f"{cfg.data.root}: the {len(dataset)} {name} clip(s) played"
                          + (f" (--max-clips {max_clips})" if max_clips is not None else "")
                          + f" are all {which}; the metrics need both classes: play more clips")
    if dataset[0].saliency is None:
        raise FusionError(f"{cfg.data.root} ({cfg.data.format}): its {name} split has no attention maps; the "
                          "fusion analysis measures the fused maps against them (DADA-2000 layouts with maps)")
    return dataset


# --------------------------------------------------------------------------------------------------------------
# One setting
# --------------------------------------------------------------------------------------------------------------


def setting_env(env_cfg, fusion: str, value: float):
    """The run's env config with one fusion setting: static at rho = ``value`` or dynamic at margin ``value``."""
    return dataclasses.replace(env_cfg, fusion=fusion, **{MODES[fusion]: float(value)})


def setting_config(cfg, fusion: str, value: float):
    """The run's config with the setting's env and the ``corrected`` protocol, for :func:`play_setting`."""
    return dataclasses.replace(cfg, env=setting_env(cfg.env, fusion, value),
                               train=dataclasses.replace(cfg.train, protocol=PROTOCOL))


def play_setting(agent, model, dataset, cfg, fusion: str, value: float, cache: BottomUpCache | None = None) -> dict:
    """Every metric of one play of ``dataset`` under one fusion setting, as drive-train scores its test: a
    fresh observer with the setting (the same saliency network), deterministic actions, the ``corrected``
    protocol and the explanation metrics of the played split. ``cache``: a bottom-up cache to read and fill
    instead of the observer's own (the bottom-up maps do not depend on the fusion, and cached maps are those
    computed afresh, bit for bit), so that settings after the first skip the bottom-up pass."""
    from ..training.rl import score

    run_cfg = setting_config(cfg, fusion, value)
    seed_everything(cfg.seed)
    observer = make_observer(model, run_cfg.env, "cpu")
    if cache is not None:
        observer.cache = cache
    metrics, _ = score(agent, dataset, observer, run_cfg)
    return metrics


def _clean(value):
    """A JSON number: None for what is NaN or absent."""
    if value is None:
        return None
    value = float(value)
    return None if not math.isfinite(value) else value


def trained_setting(env_cfg) -> tuple[str, float | None]:
    """The run's own fusion and its value (None for bottom-up, which neither mode covers)."""
    if env_cfg.fusion in MODES:
        return env_cfg.fusion, float(getattr(env_cfg, MODES[env_cfg.fusion]))
    return env_cfg.fusion, None


def analyse(run_dir: Path, checkpoint: str = DEFAULT_CHECKPOINT, split: str = "test", max_clips: int | None = None,
            rhos=GRID, margins=GRID, cache_mb: float = CACHE_MB, progress=None) -> dict:
    """Every setting's metrics (see the module's docstring), as the JSON holds them. ``cache_mb``: the memory
    of the bottom-up cache every setting shares (0: none; unused where the run's env keeps a cache folder,
    ``env.cache_dir``, which every setting's observer shares anyway)."""
    run_dir = Path(run_dir)
    from ..training.env_learner import clip_lengths

    cfg, path, label, payload = load_run(run_dir, checkpoint)
    dataset = open_played_split(cfg, split, max_clips)
    agent = restore_agent(cfg, payload)
    model = build_model(SaliencyModelConfig(checkpoint=cfg.saliency.checkpoint)).to("cpu")
    own_fusion, own_value = trained_setting(cfg.env)
    values = {"static": sorted({round(float(v), 6) for v in rhos}),
              "dynamic": sorted({round(float(v), 6) for v in margins})}
    if own_value is not None and values[own_fusion] and round(own_value, 6) not in values[own_fusion]:
        values[own_fusion] = sorted([*values[own_fusion], round(own_value, 6)])
    cache = BottomUpCache(cache_mb) if cache_mb > 0 and not cfg.env.cache_dir else None
    settings = []
    for fusion, grid in values.items():
        for value in grid:
            start, cpu = time.perf_counter(), time.process_time()
            metrics = play_setting(agent, model, dataset, cfg, fusion, value, cache)
            seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
            settings.append({"fusion": fusion, MODES[fusion]: value,
                             "trained": fusion == own_fusion and own_value is not None and
                             math.isclose(value, own_value, abs_tol=1e-6),
                             "seconds": round(seconds, 3), "cpu_seconds": round(cpu, 3),
                             "metrics": {k: _clean(metrics.get(k)) for k, *_ in METRICS} |
                             {k: _clean(metrics.get(k)) for k in EXTRA}})
            if progress is not None:
                progress(settings[-1])
    seconds = [s["seconds"] for s in settings]
    return {"run": str(run_dir), "checkpoint": label, "checkpoint_path": str(path), "epoch": int(payload["epoch"]),
            "variant": cfg.agent.variant, "split": split, "clips": len(dataset), "protocol": PROTOCOL,
            "trained": {"fusion": cfg.env.fusion, "rho": cfg.env.rho, "fusion_margin": cfg.env.fusion_margin},
            "settings": settings, "seconds_total": round(sum(seconds), 3),
            "seconds_per_setting": round(float(np.mean(seconds)), 3) if seconds else None,
            "steps_per_setting": int(sum(clip_lengths(dataset))), "bottom_up_cache_mb": cache_mb if cache else 0}


# --------------------------------------------------------------------------------------------------------------
# Outputs
# --------------------------------------------------------------------------------------------------------------


def _cell(value, fmt: str) -> str:
    return "n/a" if value is None else fmt.format(value)


def cost(result: dict) -> str:
    """What the settings cost, in a sentence."""
    seconds = [s["seconds"] for s in result["settings"]]
    text = (f"{result['steps_per_setting']} steps a setting, {result['seconds_total']:.1f} s in all: "
            f"{seconds[0]:.1f} s for the first setting")
    if len(seconds) > 1:
        text += f", {np.mean(seconds[1:]):.1f} s for each other"
    if result["bottom_up_cache_mb"]:
        text += " (they read the bottom-up maps the first computed from a shared cache)"
    return text + "."


def markdown(result: dict, figure_name: str) -> str:
    """The table: one row per setting, static then dynamic, the run's own marked."""
    trained = result["trained"]
    own = (f"static, rho = {trained['rho']:g}" if trained["fusion"] == "static" else
           f"dynamic, margin = {trained['fusion_margin']:g}" if trained["fusion"] == "dynamic" else trained["fusion"])
    lines = [f"# Fusion analysis: {result['run']}", "",
             f"Checkpoint {result['checkpoint']} (epoch {result['epoch']}, {result['variant']}), played on "
             f"{result['clips']} {result['split']} clips once per setting, nothing retrained; trained with "
             f"{own} (marked \\*). Static: S = (1 - rho) S_bu + rho S_td; dynamic: rho = min(score, margin). SIM, "
             "CC, KL, NSS: the fused map against the ground-truth attention maps, the mean over frames (KL: lower "
             f"is better); video AUC and TTA@FPR10 under the `{result['protocol']}` protocol. "
             f"{cost(result)}", "",
             "| fusion | rho / margin | " + " | ".join(h for _, h, _, _ in METRICS) + " | s |",
             "|---|---|" + "---|" * (len(METRICS) + 1)]
    for s in result["settings"]:
        value = s[MODES[s["fusion"]]]
        name = f"{s['fusion']}{' *' if s['trained'] else ''}"
        cells = [_cell(s["metrics"][k], fmt) for k, _, fmt, _ in METRICS]
        lines.append(f"| {name} | {value:g} | " + " | ".join(cells) + f" | {s['seconds']:.1f} |")
    lines += ["", f"![Each metric against rho (static) and the margin (dynamic)]({figure_name})", ""]
    return "\n".join(lines)


def figure(result: dict, path: Path) -> None:
    """One panel per metric: static against rho, dynamic against the margin, the run's own setting starred."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(13, 7))
    for ax, (key, title, _, higher) in zip(axes.flat, METRICS, strict=True):
        for fusion, style in (("static", "o-"), ("dynamic", "s--")):
            rows = [s for s in result["settings"] if s["fusion"] == fusion]
            if not rows:
                continue
            x = [s[MODES[fusion]] for s in rows]
            y = [np.nan if s["metrics"][key] is None else s["metrics"][key] for s in rows]
            line, = ax.plot(x, y, style, label=f"{fusion} (x: {'rho' if fusion == 'static' else 'margin'})")
            for s, xv, yv in zip(rows, x, y, strict=True):
                if s["trained"]:
                    ax.plot([xv], [yv], "*", color=line.get_color(), markersize=16, markeredgecolor="black",
                            label="trained setting")
        ax.set(title=f"{title} ({'higher' if higher else 'lower'} is better)", xlabel="rho / margin",
               xlim=(-0.05, 1.05))
        ax.grid(alpha=0.3)
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(f"Fusion analysis of {Path(result['run']).name}, {result['checkpoint']} "
                 f"({result['clips']} {result['split']} clips)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = partial_path(path)
    fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
    os.replace(tmp, path)


def output_paths(out: Path) -> tuple[Path, Path, Path]:
    """FILE.md, FILE.json, FILE.png."""
    return out, out.with_suffix(".json"), out.with_suffix(".png")


def parse_values(text: str, option: str) -> list[float]:
    """``0,0.5,1`` as floats in [0, 1]; an empty string: none (that mode skipped)."""
    if not text.strip():
        return []
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{option} takes comma-separated numbers, got {text!r}") from None
    if any(not 0 <= v <= 1 for v in values):
        raise argparse.ArgumentTypeError(f"{option} values must lie in [0, 1], got {text!r}")
    return values


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="drive-report fusion", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_dir", type=Path, help="the folder of a drive-train run")
    parser.add_argument("--checkpoint", default=DEFAULT_CHECKPOINT, metavar="NAME_OR_PATH",
                        help="a name in RUN_DIR/checkpoints (best.pt, the default; agent_epoch_NNN.pt) or a path")
    parser.add_argument("--split", choices=("test", "validation"), default="test")
    parser.add_argument("--max-clips", type=int, help="at most N clips of the split, evenly spaced")
    parser.add_argument("--rho", default=",".join(map(str, GRID)), metavar="R1,R2,...",
                        help="static fusion's rho values (default 0,0.1,...,1; '' skips static fusion)")
    parser.add_argument("--margins", default=",".join(map(str, GRID)), metavar="M1,M2,...",
                        help="dynamic fusion's margins (default 0,0.1,...,1; '' skips dynamic fusion)")
    parser.add_argument("--out", type=Path, help="the markdown table (default RUN_DIR/fusion.md); the JSON and "
                                                 "the figure go beside it, FILE.json and FILE.png")
    parser.add_argument("--cache-mb", type=float, default=CACHE_MB,
                        help="memory of the bottom-up cache the settings share, so that only the first computes "
                             f"the bottom-up maps (default {CACHE_MB}; 0: every setting computes them)")
    parser.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    return parser


def _progress(setting: dict) -> None:
    name = "rho" if setting["fusion"] == "static" else "margin"
    print(f"{setting['fusion']} {name}={setting[MODES[setting['fusion']]]:g}: {setting['seconds']:.1f} s "
          f"({setting['cpu_seconds']:.1f} s CPU)", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        rhos, margins = parse_values(args.rho, "--rho"), parse_values(args.margins, "--margins")
    except argparse.ArgumentTypeError as err:
        parser.error(str(err))
    if not rhos and not margins:
        parser.error("--rho and --margins are both empty: nothing to play")
    if args.max_clips is not None and args.max_clips < 1:
        parser.error(f"--max-clips must be at least 1, got {args.max_clips}")
    out = args.out if args.out is not None else args.run_dir / "fusion.md"
    if out.suffix != ".md":
        parser.error(f"--out names the markdown file, FILE.md; got {out}")
    md, js, png = output_paths(out)
    from ..runs.preflight import PreflightError
    from ..runs.run_folder import hold_run_folder, release_run_folder

    held = False
    try:
        check_run_folder(args.run_dir)  # before the outputs: a missing run folder is named as such
        if out.resolve().is_relative_to(args.run_dir.resolve()):
            # writing into the run's folder: only while no other process (its training, a resume) holds it
            held = hold_run_folder(args.run_dir)
        if problems := output_problems(out.parent, [p.name for p in (md, js, png)], args.overwrite):
            raise FusionError("; ".join(problems))
        result = analyse(args.run_dir, args.checkpoint, args.split, args.max_clips, rhos, margins, args.cache_mb,
                         progress=_progress)
        result["figure"] = png.name
        figure(result, png)
        text = markdown(result, png.name)
        atomic_write_text(js, json.dumps(result, indent=2))
        atomic_write_text(md, text)
    except (FusionError, CheckpointError, DatasetError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except PreflightError as err:
        print(f"error: {'; '.join(err.problems)}", file=sys.stderr)
        return 2
    finally:
        if held:
            release_run_folder(args.run_dir)
    print(text)
    print(f"wrote {md}, {js}, {png}")
    return 0
