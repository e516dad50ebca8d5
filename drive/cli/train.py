"""``drive-train``: RL training with validation, the best checkpoint chosen on validation, a test evaluation
(Hydra app, ``configs/train.yaml``). ``drive-train resume=RUN_DIR`` continues an interrupted run."""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from ..training.env_learner import TrainConfig, resume_config
from ..training.registry import train
from ._hydra import CONFIGS, register_schema, run_learner, to_schema

register_schema("train_schema", TrainConfig)


def to_config(cfg) -> TrainConfig:
    """The composed config as the typed schema (a mistyped key is an error naming it)."""
    return to_schema(TrainConfig, cfg)


@hydra.main(version_base="1.3", config_path=CONFIGS, config_name="train")
def run(cfg: DictConfig) -> float:
    return run_learner(cfg, TrainConfig, resume_config, train, kind="agent", tensorboard=lambda c: c.logger.tensorboard)


def main() -> None:
    run()


if __name__ == "__main__":
    main()
