"""``drive-synth``: generate a synthetic dataset from a preset (Hydra app, ``configs/synth.yaml``)."""

from __future__ import annotations

import sys

import hydra
from omegaconf import DictConfig

from ..data.synthetic import SynthConfig
from ..data.synthetic.pipeline import synthesize
from ._hydra import CONFIGS, to_schema


def to_synth_config(node) -> SynthConfig:
    """The composed config as the typed schema (a mistyped key is an error naming it)."""
    return to_schema(SynthConfig, node)


@hydra.main(version_base="1.3", config_path=CONFIGS, config_name="synth")
def run(cfg: DictConfig) -> None:
    problems = synthesize(to_synth_config(cfg.synth), cfg.out, workers=cfg.workers, check=cfg.validate)
    if problems:
        sys.exit(1)


def main() -> None:
    run()


if __name__ == "__main__":
    main()
