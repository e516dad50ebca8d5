"""``drive-probe``: a supervised GRU probe on the env's states (a floor or a ceiling for the agent), Hydra app
``configs/probe.yaml``. ``drive-probe resume=RUN_DIR`` continues an interrupted run."""

from __future__ import annotations

import logging
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig
from torch.utils.tensorboard import SummaryWriter

from ..training.probes import ProbeConfig, resume_probe_config, train_probe
from ._hydra import CONFIGS, register_schema, to_schema, user_errors
from .train import resume_overrides

register_schema("probe_schema", ProbeConfig)


@hydra.main(version_base="1.3", config_path=CONFIGS, config_name="probe")
def run(cfg: DictConfig) -> float:
    logging.getLogger("drive").setLevel(logging.INFO)
    config = to_schema(ProbeConfig, cfg)
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    with user_errors():
        if config.resume:
            run_dir = Path(config.resume)
            config = resume_probe_config(run_dir, resume_overrides(cfg, HydraConfig.get().overrides.task))
        with SummaryWriter(run_dir / "tb") as writer:
            summary = train_probe(config, run_dir, writer)
    print((run_dir / "results.md").read_text())
    print(f"results: {run_dir / 'results.json'}; checkpoints: {run_dir / 'checkpoints'}")
    value = summary["val"].get(config.train.select_metric)
    return float("nan") if value is None else float(value)


def main() -> None:
    run()


if __name__ == "__main__":
    main()
