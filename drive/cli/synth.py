"""``drive-synth``: generate a synthetic dataset from a preset (Hydra app, ``configs/synth.yaml``)."""

from __future__ import annotations

import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from ..data.synthetic import SynthConfig
from ..data.synthetic.pipeline import synthesize

CONFIGS = str(Path(__file__).resolve().parents[2] / "configs")


def to_synth_config(node) -> SynthConfig:
    """A preset node as the typed schema; an unknown or mistyped key raises an error naming it."""
    return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(SynthConfig), node))


@hydra.main(version_base="1.3", config_path=CONFIGS, config_name="synth")
def run(cfg: DictConfig) -> None:
    problems = synthesize(to_synth_config(cfg.synth), cfg.out, workers=cfg.workers, check=cfg.validate)
    if problems:
        sys.exit(1)


def main() -> None:
    run()


if __name__ == "__main__":
    main()
