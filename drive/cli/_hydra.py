"""What the Hydra entry points share: where the configs live and how a composed config becomes its schema."""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager
from functools import cache
from pathlib import Path
from typing import TypeVar

from omegaconf import OmegaConf

CONFIGS = str(Path(__file__).resolve().parents[2] / "configs")


def _given(resume) -> bool:
    return resume not in (None, "")


def _resumable(resume, kind: str) -> bool:
    """Whether ``resume`` is a run folder of this app (``kind``): only then does Hydra log and record into it."""
    from ..runs.run_folder import folder_kind

    return _given(resume) and Path(str(resume)).is_dir() and folder_kind(resume) == kind


def _run_dir(resume, fresh: str, kind: str) -> str:
    """``hydra.run.dir`` of a training app (``kind`` names it): a resumed run logs into its own folder, a new one
    into ``fresh``. ``resume=`` of anything but a run folder of this app sends Hydra to a scratch folder, so that
    it writes nothing into another app's run (or makes a folder at a mistyped path); the app then refuses."""
    if _given(resume):
        return str(resume) if _resumable(resume, kind) else _scratch_dir()
    return fresh


@cache
def _hydra_subdir(resume, stamp: str, kind: str, output_dir: str) -> str | None:
    """Where Hydra records the config and overrides (under ``output_dir``, the run folder): ``.hydra`` for a new
    run; a resumed run keeps the original record (sweep aggregation groups runs by it) and adds its own beside
    it. A new run whose folder is not empty gets no record: the app refuses to run there, and Hydra must not
    replace the record of the run already in it. (Cached: the verdict is the one taken before the run started.)"""
    from ..runs.run_folder import occupants

    if _given(resume):
        return f".hydra/resume_{stamp}" if _resumable(resume, kind) else ".hydra"
    return None if Path(output_dir).is_file() or occupants(output_dir) else ".hydra"


@cache
def _scratch_dir() -> str:
    import atexit
    import shutil
    import tempfile

    path = tempfile.mkdtemp(prefix=f"drive-rank{os.environ.get('RANK', '0')}-")
    atexit.register(shutil.rmtree, path, ignore_errors=True)
    return path


def _rank_dir(path: str) -> str:
    """``hydra.run.dir`` under torchrun: rank 0's run folder is the run's; every other process gets a scratch
    folder of its own for Hydra's record and log, removed when it exits, so that only rank 0 writes into the run
    folder (and no second folder appears when the processes start in different seconds)."""
    if int(os.environ.get("WORLD_SIZE", "1")) > 1 and int(os.environ.get("RANK", "0")) > 0:
        return _scratch_dir()
    return path


OmegaConf.register_new_resolver("drive.run_dir", _run_dir, replace=True)
OmegaConf.register_new_resolver("drive.hydra_subdir", _hydra_subdir, replace=True)


def _rank_subdir(subdir):
    """``hydra.output_subdir`` under torchrun: Hydra's record of the run from rank 0 only (also when
    ``hydra.run.dir`` is given on the command line, which every process then shares)."""
    return subdir if int(os.environ.get("RANK", "0")) == 0 else None


def _rank_log(path: str) -> str:
    """Hydra's log file: rank 0's in the run folder; another process's in its scratch folder."""
    return path if int(os.environ.get("RANK", "0")) == 0 else str(Path(_scratch_dir()) / Path(path).name)


OmegaConf.register_new_resolver("drive.rank_dir", _rank_dir, replace=True)
OmegaConf.register_new_resolver("drive.rank_subdir", _rank_subdir, replace=True)
OmegaConf.register_new_resolver("drive.rank_log", _rank_log, replace=True)

T = TypeVar("T")


def register_schema(name: str, schema: type) -> None:
    """Put an app's structured schema into Hydra's config store as ``name``; the app's primary YAML lists it
    first in its defaults, so every documented knob exists (``synth.seed=3`` needs no ``+``) and a typo in an
    override is an error naming the key, at composition, before anything runs."""
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(name=name, node=schema)


def to_schema(schema: type[T], node) -> T:
    """``node`` merged into the structured ``schema``: an unknown or mistyped key anywhere is an error naming it."""
    return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(schema), node))


@contextmanager
def user_errors():
    """Report a fault in the user's config, data or output folder as one ``error:`` line and exit 2, instead of a
    traceback: these errors name the file or key and say what to do; a traceback would only bury that."""
    from ..data.errors import DatasetError
    from ..data.synthetic.generator import OutputRefused
    from ..fileio import CheckpointError
    from ..runs.preflight import PreflightError

    try:
        yield
    except (DatasetError, OutputRefused, PreflightError, CheckpointError) as err:
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)


def resume_overrides(cfg, overrides: list[str]) -> dict:
    """The command line's overrides besides ``resume=`` as {key: composed value}, for the learner's resume
    (which applies the safe ones and refuses the rest). A group override (``logger=none``) gives the group."""
    from omegaconf import DictConfig

    chosen = {}
    for item in overrides:
        key = item.split("=", 1)[0].lstrip("+~").replace("/", ".")
        if key == "resume":
            continue
        value = OmegaConf.select(cfg, key)
        chosen[key] = OmegaConf.to_container(value) if isinstance(value, DictConfig) else value
    return chosen


@contextmanager
def process_group(device: str):
    """Join torchrun's process group for the app's run (nothing without torchrun) and leave it afterwards;
    yields the world and the run folder: rank 0's Hydra run folder, on every process."""
    from hydra.core.hydra_config import HydraConfig

    from ..runs import distributed

    try:
        here = distributed.init_from_env(device)
    except ValueError as err:  # DRIVE_DIST_TIMEOUT not a number of seconds
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
    try:
        with distributed.stop_on_timeout():
            yield here, Path(distributed.broadcast(str(HydraConfig.get().runtime.output_dir)))
    finally:
        distributed.shutdown()


def start_run_folder(cfg, config, kind: str, run_dir: Path, resume) -> tuple[Path, object]:
    """The run folder and config of a training app's run, before any file is written there: the resumed run's
    own folder, with ``resume(folder, overrides)``, its saved config and the safe overrides of the command line;
    or the new run's folder, claimed (refused unless it is empty)."""
    from hydra.core.hydra_config import HydraConfig

    from ..runs.run_folder import claim_run_folder

    if config.resume:  # continue an interrupted run in its own folder, with its own saved config
        run_dir = Path(config.resume)
        return run_dir, resume(run_dir, resume_overrides(cfg, HydraConfig.get().overrides.task))
    claim_run_folder(run_dir, kind, hand_over=True)
    return run_dir, config


def run_learner(cfg, schema: type, resume, train, kind: str, tensorboard=lambda config: True) -> float:
    """What every learner's Hydra app does: the typed config, the run folder (the resumed run's own, with its
    saved config and the safe overrides, or a new one, which must be empty), TensorBoard when
    ``tensorboard(config)``, the run, its results printed. Returns the validation value of the selection metric
    (what a Hydra sweeper optimises)."""
    import logging

    from torch.utils.tensorboard import SummaryWriter

    logging.getLogger("drive").setLevel(logging.INFO)
    config = to_schema(schema, cfg)
    with user_errors(), process_group(config.device) as (here, run_dir):
        run_dir, config = start_run_folder(cfg, config, kind, run_dir, resume)
        if tensorboard(config) and here.main:  # under torchrun rank 0 alone logs and writes
            with SummaryWriter(run_dir / "tb") as writer:
                summary = train(config, run_dir, writer)
        else:
            summary = train(config, run_dir)
    if not here.main:
        return float("nan")
    print((run_dir / "results.md").read_text())
    print(f"results: {run_dir / 'results.json'}; checkpoints: {run_dir / 'checkpoints'}")
    value = summary["val"].get(config.train.select_metric)
    return float("nan") if value is None else float(value)
