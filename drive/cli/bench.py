"""``drive-bench``: the speed table. Foveation, saliency forward against this machine's matmul rate, env steps
with and without the bottom-up cache, SAC updates (beside stable-baselines3 when installed) and end-to-end
training throughput, at the synthetic default and at DRIVE's 480x640 MLNet setting, with each section's peak
memory. Each section runs in a fresh process; every figure is a median of repeats and every ratio compares two
figures of the same run.

    drive-bench                         # the full table on the CPU (27 min on 2 idle cores, most of it MLNet)
    drive-bench --only agent            # the SAC update rates alone (about a minute)
    drive-bench --device cuda           # the same on a GPU
    drive-bench --device cuda --nproc 4 # also env steps/s per GPU on 4 GPUs at once, and the scaling efficiency
    drive-bench --quick                 # tiny frames, few repeats: checks that everything runs
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..benchmarks.isolation import run_isolated
from ..fileio import atomic_write_text
from ..runs.checkpoints import cpu_name

SECTIONS = "drive.benchmarks.sections"
SETTING_NAMES = ("synthetic", "drive")

VISION_ROWS = [
    ("matmul GFLOP/s (float32 2048², this run)", "matmul_gflops", "{:.1f}"),
    ("foveation frames/s, batched", "foveation_fps", "{:.1f}"),
    ("foveation frames/s, per-sample loop", "foveation_loop_fps", "{:.1f}"),
    ("foveation batched / loop", "foveation_speedup", "{:.2f}x"),
    ("foveation of the batch, ms", "foveation_ms", "{:.1f}"),
    ("saliency forward of the batch, ms", "saliency_forward_ms", "{:.1f}"),
    ("saliency GFLOP/s", "saliency_gflops", "{:.1f}"),
    ("saliency GFLOP/s / matmul GFLOP/s", "saliency_fraction_of_matmul", "{:.2f}"),
    ("env step (cache warm), ms", "step_ms_cached", "{:.1f}"),
    ("env step / saliency forward", "step_over_forward", "{:.2f}"),
    ("env step (cache warm, band cache), ms", "step_ms_band_cached", "{:.1f}"),
    ("env step / saliency forward, band cache", "step_over_forward_band_cached", "{:.2f}"),
    ("band cache speed-up of the step", "band_cache_speedup", "{:.2f}x"),
    ("env steps/s, cache", "env_steps_per_s_cached", "{:.1f}"),
    ("env steps/s, no cache", "env_steps_per_s_uncached", "{:.1f}"),
    ("cache speed-up", "cache_speedup", "{:.2f}x"),
    ("peak RSS, MiB", "peak_rss_mb", "{:.0f}"),
    ("peak CUDA memory, MiB", "peak_cuda_mb", "{:.0f}"),
]
TRAINING_ROWS = [
    ("env steps/s, training (updates included)", "train_env_steps_per_s", "{:.1f}"),
    ("updates/s while training", "train_updates_per_s", "{:.1f}"),
    ("env steps/s, training, 1 update of 256 per step", "train_env_steps_per_s_large_batch", "{:.1f}"),
    ("speed-up of 1 update of 256 per step", "large_batch_speedup", "{:.2f}x"),
    ("env steps/s, training, band cache warm", "train_env_steps_per_s_band_cached", "{:.1f}"),
    ("speed-up of the band cache", "band_cached_speedup", "{:.2f}x"),
    ("env steps/s, env alone", "env_only_steps_per_s", "{:.1f}"),
    ("share of time in updates", "update_share", "{:.2f}"),
    ("peak RSS, MiB", "peak_rss_mb", "{:.0f}"),
    ("peak CUDA memory, MiB", "peak_cuda_mb", "{:.0f}"),
]
AGENT_ROWS = [
    ("DRIVE sac_rae", "sac_rae"),
    ("sac_mlp", "sac_mlp"),
    ("generic SAC (SB3's network shape)", "generic"),
    ("stable-baselines3 SAC", "sb3"),
]


def measure(device: str, repeats: int, updates: int, steps: int, quick: bool, threads: int | None,
            only: list[str] | None = None) -> dict:
    """Every section, each in its own process: {section name: figures}."""
    wanted = set(only or ("vision", "agent", "training"))
    sections = {"idle": run_isolated(f"{SECTIONS}:idle", threads, device=device)}
    for name in SETTING_NAMES:
        if "vision" in wanted:
            sections[f"vision/{name}"] = run_isolated(f"{SECTIONS}:vision", threads, setting_name=name,
                                                      device=device, repeats=repeats, quick=quick)
    if "agent" in wanted:
        sections["agent"] = run_isolated(f"{SECTIONS}:agent_updates", threads, device=device, updates=updates,
                                         repeats=repeats, quick=quick)
    for name in SETTING_NAMES:
        if "training" in wanted:
            sections[f"training/{name}"] = run_isolated(f"{SECTIONS}:training", threads, setting_name=name,
                                                        device=device, repeats=max(1, repeats // 2 + 1),
                                                        steps=steps, quick=quick)
    return sections


def _column(figures: dict) -> str:
    h, w = figures["frame_size"]
    return f"{figures['model']} {h}x{w} B={figures['batch']}"


def _table(title: str, sections: dict, prefix: str, rows) -> list[str]:
    names = [n for n in sections if n.startswith(prefix)]
    if not names:
        return []
    lines = [f"| {title} | " + " | ".join(f"{n.split('/')[1]}: {_column(sections[n])}" for n in names) + " |",
             "|---|" + "---|" * len(names)]
    for label, key, fmt in rows:
        if any(key in sections[n] for n in names):
            cells = [fmt.format(sections[n][key]) if key in sections[n] else "" for n in names]
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines + [""]


def scaling_lines(figures: dict | None, skipped: str | None) -> list[str]:
    """The scaling table (``--nproc N``), or the line saying why it was skipped."""
    if skipped:
        return [f"scaling: skipped: {skipped}", ""]
    if figures is None:
        return []
    n = figures["nproc"]
    per = ", ".join(f"{rate:.1f}" for rate in figures["env_steps_per_s_per_process"])
    return [f"| env steps/s, {figures['setting']} setting, {figures['device']} | 1 process | {n} processes |",
            "|---|---|---|",
            f"| per process (GPU) | {figures['env_steps_per_s_alone']:.1f} | {per} |",
            f"| total | {figures['env_steps_per_s_alone']:.1f} | {figures['env_steps_per_s_total']:.1f} |",
            f"| scaling efficiency (mean per GPU / alone) | | {figures['scaling_efficiency']:.2f} |", ""]


def markdown(report: dict) -> str:
    """The report as markdown tables (what ``drive-bench`` prints)."""
    sections = report["sections"]
    lines = [f"device `{report['device']}` ({report.get('gpu') or report['cpu']}), {report['threads']} threads, "
             f"torch {report['torch']}{', quick mode' if report['quick'] else ''}; idle process "
             f"{sections['idle']['peak_rss_mb']:.0f} MiB peak RSS (included in every peak below)", ""]
    lines += _table("vision and environment", sections, "vision/", VISION_ROWS)
    if "agent" in sections:
        agent = sections["agent"]
        lines += ["| SAC updates/s (state 128, batch 64, hidden 64) | updates/s | ratio to SB3 |", "|---|---|---|"]
        for label, key in AGENT_ROWS:
            if f"{key}_updates_per_s" in agent:
                ratio = agent.get(f"{key}_over_sb3")
                lines.append(f"| {label} | {agent[f'{key}_updates_per_s']:.1f} | "
                             f"{'' if ratio is None else f'{ratio:.2f}x'} |")
        if not agent["sb3_installed"]:
            lines.append("| stable-baselines3 SAC | not installed | |")
        lines += [f"| peak RSS, MiB | {agent['peak_rss_mb']:.0f} | |", ""]
    lines += _table("end-to-end training (sac_rae)", sections, "training/", TRAINING_ROWS)
    lines += scaling_lines(report.get("scaling"), report.get("scaling_skipped"))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="drive-bench", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu", help="cpu | cuda | cuda:N")
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats per figure (the median is kept)")
    parser.add_argument("--updates", type=int, default=500, help="SAC updates per timed repeat")
    parser.add_argument("--steps", type=int, default=8, help="batched env steps per timed training repeat")
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's choice)")
    parser.add_argument("--only", nargs="+", choices=["vision", "agent", "training"], default=None)
    parser.add_argument("--quick", action="store_true", help="tiny frames and few updates (a check, not a result)")
    parser.add_argument("--nproc", type=int, default=1,
                        help="also measure env steps/s per GPU with N processes at once, one GPU each, and the "
                             "scaling efficiency (needs --device cuda and N GPUs; skipped otherwise)")
    parser.add_argument("--out", default="outputs/benchmarks/speed.json")
    args = parser.parse_args(argv)
    if args.device.startswith("cuda"):
        import torch

        if not torch.cuda.is_available():
            parser.error("--device cuda: this PyTorch build sees no CUDA device")
    import torch

    report = {"device": args.device, "cpu": cpu_name(), "torch": torch.__version__,
              "threads": args.threads or torch.get_num_threads(), "quick": args.quick,
              "gpu": torch.cuda.get_device_name(args.device) if args.device.startswith("cuda") else None}
    if args.nproc < 1:
        parser.error(f"--nproc {args.nproc}: give 1 or more processes")
    report["sections"] = measure(args.device, args.repeats, args.updates, args.steps, args.quick, args.threads,
                                 args.only)
    if args.nproc > 1:
        from ..benchmarks.scaling import scaling, skip_reason

        report["scaling_skipped"] = skip_reason(args.nproc, args.device)
        if report["scaling_skipped"] is None:
            report["scaling"] = scaling(args.nproc, args.device, steps=20 if args.quick else 200,
                                        repeats=1 if args.quick else 3, quick=args.quick)
    text = markdown(report)
    atomic_write_text(args.out, json.dumps(report, indent=2))
    atomic_write_text(Path(args.out).with_suffix(".md"), text)
    print(text)
    print(f"written to {args.out} and {Path(args.out).with_suffix('.md')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
