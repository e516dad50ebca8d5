"""``drive-train-baseline``: a feature anticipator (DSA-RNN, AdaLEA, UString, DSTA) on the shared run skeleton
(Hydra app, ``configs/baseline.yaml``). ``drive-train-baseline resume=RUN_DIR`` continues an interrupted run."""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from ..training.anticipators import BaselineRunConfig, resume_baseline_config, train_baseline
from ._hydra import CONFIGS, register_schema, run_learner

register_schema("baseline_schema", BaselineRunConfig)


@hydra.main(version_base="1.3", config_path=CONFIGS, config_name="baseline")
def run(cfg: DictConfig) -> float:
    return run_learner(cfg, BaselineRunConfig, resume_baseline_config, train_baseline, kind="baseline")


def main() -> None:
    run()


if __name__ == "__main__":
    main()
