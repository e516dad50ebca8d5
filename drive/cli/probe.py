"""``drive-probe``: a supervised GRU probe on the env's states (a floor or a ceiling for the agent), Hydra app
``configs/probe.yaml``. ``drive-probe resume=RUN_DIR`` continues an interrupted run."""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from ..training.probes import ProbeConfig, resume_probe_config, train_probe
from ._hydra import CONFIGS, register_schema, run_learner

register_schema("probe_schema", ProbeConfig)


@hydra.main(version_base="1.3", config_path=CONFIGS, config_name="probe")
def run(cfg: DictConfig) -> float:
    return run_learner(cfg, ProbeConfig, resume_probe_config, train_probe, kind="probe")


def main() -> None:
    run()


if __name__ == "__main__":
    main()
