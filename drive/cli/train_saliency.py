"""``drive-train-saliency``: pretrain a saliency network (Hydra app, ``configs/saliency.yaml``)."""

from __future__ import annotations

import logging
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig
from torch.utils.tensorboard import SummaryWriter

from ..training.saliency import SaliencyTrainConfig, train_saliency
from ._hydra import CONFIGS, register_schema, to_schema, user_errors

register_schema("saliency_schema", SaliencyTrainConfig)


def to_config(cfg) -> SaliencyTrainConfig:
    """The composed config as the typed schema (a mistyped key is an error naming it)."""
    return to_schema(SaliencyTrainConfig, cfg)


@hydra.main(version_base="1.3", config_path=CONFIGS, config_name="saliency")
def run(cfg: DictConfig) -> float:
    logging.getLogger("drive").setLevel(logging.INFO)
    config = to_config(cfg)
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    with user_errors(), SummaryWriter(run_dir / "tb") as writer:
        summary = train_saliency(config, run_dir, writer)
    best = summary["best"]
    print(f"best epoch {best['epoch']}: val CC {best['val']['cc']:.3f}, SIM {best['val']['sim']:.3f}, "
          f"KLD {best['val']['kld']:.3f}")
    if "test" in summary:
        test = summary["test"]
        scores = ", ".join(f"{name} {test[key]:.3f}" for name, key in
                           (("CC", "cc"), ("SIM", "sim"), ("KLD", "kld"), ("NSS", "nss"), ("AUC-Judd", "auc_judd"))
                           if test.get(key) is not None)  # NSS and AUC need fixation points
        print(f"test ({test['clips']} clips): {scores}")
    print(f"checkpoint {summary['best_checkpoint']}; metrics {run_dir / 'metrics.json'}")
    return float(best["val"]["cc"])


def main() -> None:
    run()


if __name__ == "__main__":
    main()
