"""``drive-demo``: the README's main job on the embedded synthetic default.

Generate the ``small`` synthetic dataset and validate it, then train DRIVE's agent briefly on it (the saliency
network is pretrained first), evaluate the checkpoint chosen on validation on the test split, and print the
metric table. The agent is ``experiment=drive_plus`` (the learning benchmark's best combination,
docs/results.md) unless ``--experiment`` names another preset of ``configs/experiment/`` (``drive``: the paper's).
About a minute and a half on a 2-core laptop CPU.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from omegaconf import OmegaConf

from ..data import DataConfig, open_dataset
from ..data.summary import format_summary, summarize
from ..data.synthetic.generator import OutputRefused
from ..data.synthetic.pipeline import load_preset, synthesize
from ..runs.preflight import PreflightError
from ..runs.run_folder import claim_run_folder
from ..seeding import seed_everything
from ..training.env_learner import TrainConfig
from ..training.registry import train
from ._hydra import CONFIGS


def with_experiment(cfg: TrainConfig, name: str) -> TrainConfig:
    """``cfg`` with ``configs/experiment/<name>.yaml`` applied as ``drive-train experiment=<name>`` applies it:
    the presets and group options its defaults name (``- drive_plus``, ``override /agent: sl``), then its own keys."""
    demo_experiment(name)
    choices, own = _resolved(name)
    merged = OmegaConf.structured(cfg)
    for group, value in choices:
        merged = OmegaConf.merge(merged, {group: _group_option(group, value)})
    return OmegaConf.to_object(OmegaConf.merge(merged, own))


def _resolved(name: str):
    """What ``configs/experiment/<name>.yaml`` applies, as Hydra merges it: the (group, option) pairs its defaults
    choose and its own keys, each after those of a preset it extends (a plain entry, ``- drive_plus``)."""
    preset = OmegaConf.load(Path(CONFIGS) / "experiment" / f"{name}.yaml")
    choices: list[tuple[str, str]] = []
    own = OmegaConf.create({})
    for entry in preset.get("defaults", []):
        if isinstance(entry, str):
            if entry != "_self_":
                parent_choices, parent_own = _resolved(entry)
                choices += parent_choices
                own = OmegaConf.merge(own, parent_own)
            continue
        choices += [(key.split("/")[-1], value) for key, value in dict(entry).items()]  # {"override /agent": "sl"}
    return choices, OmegaConf.merge(own, {k: v for k, v in preset.items() if k != "defaults"})


#: The config groups a demo experiment may set: the agent and the environment. A preset that sets the data or the
#: saliency network (``sac_ae_mlnet``: DADA-2000 at 480x640 with MLNet) is a run of its own, for drive-train.
DEMO_GROUPS = ("agent", "env")


def _sets_groups(name: str) -> set[str]:
    """The config groups and top-level nodes an experiment preset sets, with those of the presets it extends
    (``override /data: x`` sets ``data``)."""
    choices, own = _resolved(name)
    return {group for group, _ in choices} | set(own)


def demo_experiments() -> dict[str, set[str]]:
    """Every preset of ``configs/experiment/`` -> what it sets beyond the demo's agent and environment."""
    return {path.stem: _sets_groups(path.stem) - set(DEMO_GROUPS) - {"train", "seed", "logger"}
            for path in sorted((Path(CONFIGS) / "experiment").glob("*.yaml"))}


def demo_experiment(name: str) -> str:
    """``name`` if the demo can run that preset on its own data; else ``PreflightError`` naming the choices."""
    presets = demo_experiments()
    runnable = sorted(k for k, extra in presets.items() if not extra)
    if name in presets and presets[name]:
        raise PreflightError([f"--experiment {name} sets {', '.join(sorted(presets[name]))}, which the demo keeps "
                              f"its own (its synthetic data and light saliency network); run it with drive-train "
                              f"experiment={name}, or give the demo one of: {', '.join(runnable)}"])
    if name not in presets:
        raise PreflightError([f"--experiment {name!r} is not a preset of configs/experiment/; the demo runs one of: "
                              f"{', '.join(runnable)}"])
    return name


def _group_option(group: str, name: str):
    """``configs/<group>/<name>.yaml`` with the options of its own group its defaults list first (``- sac_rae``
    then ``- _self_``)."""
    option = OmegaConf.load(Path(CONFIGS) / group / f"{name}.yaml")
    own = {k: v for k, v in option.items() if k != "defaults"}
    parts = [own if entry == "_self_" else _group_option(group, entry) for entry in option.get("defaults", [])]
    return OmegaConf.merge(*parts) if "_self_" in option.get("defaults", []) else OmegaConf.merge(*parts, own)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="drive-demo", description=__doc__)
    parser.add_argument("--preset", default="small", help="synthetic preset (configs/synth/<preset>.yaml)")
    parser.add_argument("--out", default=None, help="dataset root (default: data/synthetic/<preset>)")
    parser.add_argument("--run-dir", default=None,
                        help="training run folder, absent or empty (default: outputs/demo/<preset>/<time>)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--experiment", default="drive_plus",
                        help="the agent preset of configs/experiment/ (default drive_plus; drive: the paper's)")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    seed_everything(args.seed)
    cfg = load_preset(args.preset, seed=args.seed)
    out = Path(args.out or f"data/synthetic/{cfg.name}")
    run_dir = Path(args.run_dir or f"outputs/demo/{cfg.name}/{time.strftime('%Y-%m-%d_%H-%M-%S')}")
    try:  # before any compute: the agent preset must exist and the run folder must be absent or empty
        train_cfg = with_experiment(TrainConfig(data=DataConfig(root=str(out / "dada_small"), synthetic_preset=None),
                                                seed=args.seed), args.experiment)
        claim_run_folder(run_dir, "agent", hand_over=True, key="--run-dir")
    except PreflightError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    try:
        if synthesize(cfg, out, workers=args.workers):
            return 1
    except OutputRefused as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if "dada_small" not in cfg.formats:
        print("the demo trains on the dada_small layout; this preset does not write it", file=sys.stderr)
        return 1
    for split in cfg.dada_small.splits:
        dataset = open_dataset(out / "dada_small", "dada_small", split, frame_interval=5)
        print(format_summary(f"dada_small/{split} (as read, every 5 frames)", summarize(dataset)))
    print(f"training DRIVE's agent (experiment={args.experiment}, {train_cfg.agent.variant}) for "
          f"{train_cfg.train.epochs} epochs in {run_dir}")
    try:
        train(train_cfg, run_dir)
    except PreflightError as err:  # e.g. --run-dir naming a folder that holds another run
        print(f"error: {err}", file=sys.stderr)
        return 2
    print((run_dir / "results.md").read_text())
    print(f"done in {time.perf_counter() - started:.0f} s; results in {run_dir / 'results.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
