"""What the Hydra entry points share: where the configs live and how a composed config becomes its schema."""

from __future__ import annotations

import itertools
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
    into a folder of its own made from ``fresh`` (:func:`_fresh_dir`). ``resume=`` of anything but a run folder of
    this app sends Hydra to a scratch folder, so that it writes nothing into another app's run (or makes a folder
    at a mistyped path); the app then refuses."""
    if _given(resume):
        return str(resume) if _resumable(resume, kind) else _scratch_dir()
    return _fresh_dir(fresh)


@cache
def _fresh_dir(path: str) -> str:
    """The default folder of a new launch (``outputs/<app>/<time>``), made by this process and so its own:
    ``path`` if this process creates it, otherwise the first of ``path-1``, ``path-2``, ... it creates. Two
    launches in the same second (the time has one-second steps) thus get two folders instead of one refused by
    the other's lock, and a folder already there is never shared. ``hydra.run.dir=`` given on the command line
    replaces this default, and with it the suffix: that folder is the one asked for, and the run lock decides
    who gets it. Under torchrun only rank 0 makes the folder (the others log into scratch folders). Cached: one
    folder per process, however often Hydra resolves its run folder. A sweep's default folder
    (``multirun/<app>/<time>``) is made the same way by the launching process; the resolver is registered with
    OmegaConf's cache, which Hydra copies into every job's config and which travels with it when it is pickled,
    so a job run by a parallel or cluster launcher in another process reads that folder and makes none."""
    if _rank() > 0:
        return path
    base = Path(path)
    base.parent.mkdir(parents=True, exist_ok=True)
    for attempt in itertools.count():
        candidate = base if attempt == 0 else base.with_name(f"{base.name}-{attempt}")
        try:
            candidate.mkdir()  # atomic: of two processes making the same folder exactly one succeeds
        except FileExistsError:
            continue
        return str(candidate)
    raise AssertionError("unreachable")


def _rank() -> int:
    return int(os.environ.get("RANK", "0"))


def _may_record(folder: Path, resume, kind: str) -> bool:
    """Whether Hydra may write its record and log into ``folder`` for this launch: only on rank 0, only for a
    resumed run of this app in its own folder or a new run in an absent or empty one, and only once this process
    holds the folder's lock (taken here, before Hydra writes a byte: of two launches into one folder at the same
    moment exactly one gets it; the other writes nothing there, and its app then refuses naming the holder)."""
    from ..runs.preflight import PreflightError
    from ..runs.run_folder import hold_run_folder, occupants

    if _rank() > 0:
        return False
    if _given(resume):
        if not (_resumable(resume, kind) and Path(str(resume)).resolve() == folder.resolve()):
            return False
    elif folder.is_file() or occupants(folder):
        return False
    try:
        hold_run_folder(folder, take_stale=_given(resume))  # resume= takes a stale lock of this host over
    except PreflightError:
        return False
    return True


@cache
def _hydra_subdir(resume, stamp: str, kind: str, output_dir: str) -> str | None:
    """Where Hydra records the config and overrides (under ``output_dir``, the run folder): ``.hydra`` for a new
    run; a resumed run keeps the original record (sweep aggregation groups runs by it) and adds its own beside
    it. A launch that may not write there (see :func:`_may_record`: the folder holds something else, or another
    process runs there) gets no record: the app refuses to run, and Hydra must not replace the record of the run
    already in it. ``resume=`` of anything but a run of this app records into the scratch folder Hydra was sent
    to. (Cached: the verdict is the one taken before the run started.)"""
    if _given(resume) and not _resumable(resume, kind):
        return ".hydra"
    if not _may_record(Path(output_dir), resume, kind):
        return None
    return f".hydra/resume_{stamp}" if _given(resume) else ".hydra"


def _job_log(path: str, resume, kind: str) -> str:
    """Hydra's job log: in the run folder when this launch may record there (:func:`_may_record`), else in a
    scratch folder of its own, so that a refused launch leaves no trace in a folder it does not own."""
    folder = Path(path).parent
    if _given(resume) and not _resumable(resume, kind):
        return path  # Hydra was sent to a scratch folder already
    return path if _may_record(folder, resume, kind) else str(Path(_scratch_dir()) / Path(path).name)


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
OmegaConf.register_new_resolver("drive.fresh_dir", _fresh_dir, replace=True, use_cache=True)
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
OmegaConf.register_new_resolver("drive.job_log", _job_log, replace=True)

T = TypeVar("T")

try:
    from hydra.experimental.callback import Callback
except ImportError:  # pragma: no cover  (hydra-core < 1.1 has no callbacks; the project needs 1.3)
    Callback = object


class SweepRecord(Callback):
    """Hydra replaces a sweep folder's ``multirun.yaml`` before it launches the first job, even when every job
    is then refused (each job's folder holds an earlier run). This callback (listed under ``hydra.callbacks`` of
    every app's config) keeps the record that was there: when the sweep ran no job, the old record is put back
    as it was; when some job ran, the old record is kept beside the new one as ``multirun.<time>.yaml`` (the
    time it was written), so a sweep extended with new jobs loses no record of the earlier ones."""

    def on_multirun_start(self, config, **kwargs) -> None:
        import atexit
        import time

        record = Path(str(config.hydra.sweep.dir)) / "multirun.yaml"
        if record.is_file():
            atexit.register(_keep_sweep_record, record, record.read_bytes(), record.stat().st_mtime, time.time())


def _keep_sweep_record(record: Path, old: bytes, written: float, started: float) -> None:
    import datetime

    from ..fileio import atomic_write_bytes

    def ran(path: Path) -> bool:  # a job of this sweep wrote something below the sweep folder
        return path.is_file() and path != record and path.stat().st_mtime >= started

    if not record.is_file() or record.read_bytes() == old:
        return
    if any(ran(path) for path in record.parent.rglob("*")):
        stamp = datetime.datetime.fromtimestamp(written).strftime("%Y-%m-%d_%H-%M-%S")
        kept = record.with_name(f"multirun.{stamp}.yaml")
        if not kept.exists():
            atomic_write_bytes(kept, old)
    else:
        atomic_write_bytes(record, old)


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
    from ..runs.run_folder import release_run_folder

    try:
        here = distributed.init_from_env(device)
    except ValueError as err:  # DRIVE_DIST_TIMEOUT not a number of seconds
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
    try:
        with distributed.stop_on_timeout():
            run_dir = Path(distributed.broadcast(str(HydraConfig.get().runtime.output_dir)))
            try:
                yield here, run_dir
            finally:
                release_run_folder(run_dir)  # the folder's lock, taken before Hydra wrote there
    finally:
        distributed.shutdown()


def start_run_folder(cfg, config, kind: str, run_dir: Path, resume) -> tuple[Path, object]:
    """The run folder and config of a training app's run, before any file is written there: the resumed run's
    own folder, with ``resume(folder, overrides)``, its saved config and the safe overrides of the command line;
    or the new run's folder, claimed (refused unless it is empty)."""
    from hydra.core.hydra_config import HydraConfig

    from ..runs.run_folder import claim_run_folder, lock_run_folder

    if config.resume:  # continue an interrupted run in its own folder, with its own saved config
        run_dir = Path(config.resume)
        if run_dir.is_dir():
            lock_run_folder(run_dir)  # refused while another process runs there
        return run_dir, resume(run_dir, resume_overrides(cfg, HydraConfig.get().overrides.task))
    claim_run_folder(run_dir, kind, hand_over=True)
    return run_dir, config


@contextmanager
def tool_folder(kind: str):
    """The Hydra run folder of an app that is no training run (``kind``: a key of ``TOOLS``), claimed for this
    process as the training apps claim theirs (absent or empty, one process at a time), and given back after."""
    from hydra.core.hydra_config import HydraConfig

    from ..runs.run_folder import claim_run_folder, release_run_folder

    run_dir = Path(HydraConfig.get().runtime.output_dir)
    claim_run_folder(run_dir, kind)
    try:
        yield run_dir
    finally:
        release_run_folder(run_dir)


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
