"""``drive-train-saliency``: pretrain a saliency network (Hydra app, ``configs/saliency.yaml``).

``torchrun --nproc-per-node N -m drive.cli.train_saliency ...`` runs it on N processes (DistributedDataParallel);
``drive-train-saliency resume=RUN_DIR`` continues an interrupted run with its saved config."""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig
from torch.utils.tensorboard import SummaryWriter

from ..pretraining.saliency import SaliencyTrainConfig, train_saliency
from ..runs.workspace import saved_config
from ._hydra import CONFIGS, process_group, register_schema, start_run_folder, to_schema, user_errors

register_schema("saliency_schema", SaliencyTrainConfig)


#: What ``resume=RUN`` may change besides continuing: how long the run goes and what it keeps.
RESUMABLE = ("epochs", "keep_checkpoints")


def to_config(cfg) -> SaliencyTrainConfig:
    """The composed config as the typed schema (a mistyped key is an error naming it)."""
    return to_schema(SaliencyTrainConfig, cfg)


def resume_config(run_dir, overrides: dict | None = None) -> SaliencyTrainConfig:
    """The config a pretraining run was started with, set to resume it, with ``overrides`` (keys from
    :data:`RESUMABLE` only) applied."""
    return saved_config(SaliencyTrainConfig, "saliency", run_dir, overrides, app="drive-train-saliency",
                        allowed=RESUMABLE)


@hydra.main(version_base="1.3", config_path=CONFIGS, config_name="saliency")
def run(cfg: DictConfig) -> float:
    logging.getLogger("drive").setLevel(logging.INFO)
    config = to_config(cfg)
    with user_errors(), process_group(config.device) as (here, run_dir):
        run_dir, config = start_run_folder(cfg, config, "saliency", run_dir, resume_config)
        if not here.main:  # rank 0 alone writes TensorBoard, checkpoints and metrics.json
            train_saliency(config, run_dir)
            return float("nan")
        with SummaryWriter(run_dir / "tb") as writer:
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
