"""``drive-train``: RL training with validation, the best checkpoint chosen on validation, a test evaluation
(Hydra app, ``configs/train.yaml``). ``drive-train resume=RUN_DIR`` continues an interrupted run."""

from __future__ import annotations

import logging
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig
from torch.utils.tensorboard import SummaryWriter

from ..training.rl import TrainConfig, resume_config, train
from ._hydra import CONFIGS, to_schema


def to_config(cfg) -> TrainConfig:
    """The composed config as the typed schema (a mistyped key is an error naming it)."""
    return to_schema(TrainConfig, cfg)


@hydra.main(version_base="1.3", config_path=CONFIGS, config_name="train")
def run(cfg: DictConfig) -> float:
    logging.getLogger("drive").setLevel(logging.INFO)
    config = to_config(cfg)
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    if config.resume:  # continue an interrupted run in its own folder, with its own saved config
        run_dir = Path(config.resume)
        config = resume_config(run_dir)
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
