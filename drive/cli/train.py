"""``drive-train``: RL training with validation, the best checkpoint chosen on validation, a test evaluation
(Hydra app, ``configs/train.yaml``). ``drive-train resume=RUN_DIR`` continues an interrupted run."""

from __future__ import annotations

import logging
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from torch.utils.tensorboard import SummaryWriter

from ..training.rl import TrainConfig, resume_config, train
from ._hydra import CONFIGS, register_schema, to_schema, user_errors

register_schema("train_schema", TrainConfig)


def resume_overrides(cfg: DictConfig, overrides: list[str]) -> dict:
    """The command line's overrides besides ``resume=`` as {key: composed value}, for :func:`resume_config`
    (which applies the safe ones and refuses the rest). A group override (``logger=none``) gives the group."""
    chosen = {}
    for item in overrides:
        key = item.split("=", 1)[0].lstrip("+~").replace("/", ".")
        if key == "resume":
            continue
        value = OmegaConf.select(cfg, key)
        chosen[key] = OmegaConf.to_container(value) if isinstance(value, DictConfig) else value
    return chosen


def to_config(cfg) -> TrainConfig:
    """The composed config as the typed schema (a mistyped key is an error naming it)."""
    return to_schema(TrainConfig, cfg)


@hydra.main(version_base="1.3", config_path=CONFIGS, config_name="train")
def run(cfg: DictConfig) -> float:
    logging.getLogger("drive").setLevel(logging.INFO)
    config = to_config(cfg)
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    with user_errors():
        if config.resume:  # continue an interrupted run in its own folder, with its own saved config
            run_dir = Path(config.resume)
            config = resume_config(run_dir, resume_overrides(cfg, HydraConfig.get().overrides.task))
        if config.logger.tensorboard:
            with SummaryWriter(run_dir / "tb") as writer:
                summary = train(config, run_dir, writer)
        else:
            summary = train(config, run_dir)
    print((run_dir / "results.md").read_text())
    print(f"results: {run_dir / 'results.json'}; checkpoints: {run_dir / 'checkpoints'}")
    value = summary["val"].get(config.train.select_metric)
    return float("nan") if value is None else float(value)


def main() -> None:
    run()


if __name__ == "__main__":
    main()
