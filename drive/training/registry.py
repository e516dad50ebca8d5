"""The one map from ``algo=`` to the learner that runs it, and ``drive-train``'s entry points: :func:`train`
runs the learner's workspace, :func:`check_train` its preflight. No learner imports another; this module
imports them all."""

from __future__ import annotations

from pathlib import Path

from ..runs.preflight import PreflightError
from .algo import ALGOS, SB3_CLASSES
from .env_learner import EnvWorkspace, TrainConfig
from .env_learner import check_train as _check
from .rl import RLWorkspace
from .sb3 import SB3Workspace
from .tabular import TabularWorkspace

#: ``algo.name`` -> the workspace class of the learner.
LEARNERS: dict[str, type[EnvWorkspace]] = {"sac_drive": RLWorkspace, "q_learning": TabularWorkspace,
                                            "sarsa": TabularWorkspace, **{name: SB3Workspace for name in SB3_CLASSES}}
assert set(LEARNERS) == set(ALGOS)


def check_train(cfg: TrainConfig, prepare=None, world_size: int = 1) -> None:
    """Raise :class:`~drive.runs.preflight.PreflightError` listing every problem of a ``drive-train`` config and
    its data: the checks every environment learner passes, then those of the learner ``algo.name`` names."""
    _check(cfg, LEARNERS.get(cfg.algo.name), prepare, world_size)


def train(cfg: TrainConfig, run_dir: str | Path, writer=None) -> dict:
    """Train, validate every epoch, keep the checkpoint best on validation, test it once; return the summary.

    Before any compute the preflight checks the config and the data (every problem at once). With
    ``cfg.resume`` the run continues from its newest intact epoch checkpoint, or, if it was killed before its
    first epoch ended, from its saliency pretraining's last checkpoint.
    """
    return workspace_class(cfg.algo.name)(cfg, run_dir, writer).run()


def workspace_class(algo: str) -> type[EnvWorkspace]:
    """The run-skeleton learner of ``algo.name`` (one of :data:`ALGOS`)."""
    if algo not in LEARNERS:
        raise PreflightError([f"algo.name={algo!r} is unknown; choose one of {', '.join(ALGOS)}"])
    return LEARNERS[algo]
