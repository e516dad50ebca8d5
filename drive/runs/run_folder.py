"""A run folder is one run: which app a folder belongs to, the refusal to start a run where anything is already,
and ``run.json``, the record of how each launch of the run ran.

A new run starts only in an absent or empty folder; Hydra's own record (``.hydra/``) and its job log
(``<app>.log``) are the only things allowed there, since Hydra makes them before the app starts. Anything else (an
earlier run's results or checkpoints, a user's files) is refused before any compute, naming the folder and what
it holds; ``resume=FOLDER`` is the way to continue a run, and only in a folder of the same app.

``run.json`` holds the app and one entry per launch (the first and each resume): the command line, the number of
processes and their backend, the devices, the versions of Python, torch and numpy, the package version with the
git commit, and the machine.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import shlex
import sys
from pathlib import Path

from ..fileio import atomic_write_text
from . import distributed
from .checkpoints import code_version, machine_info
from .preflight import PreflightError

RUN_RECORD = "run.json"

#: The checkpoint kind of each training app, which names its epoch checkpoints (``<kind>_epoch_NNN.pt``).
APPS = {"agent": "drive-train", "baseline": "drive-train-baseline", "probe": "drive-probe",
        "saliency": "drive-train-saliency"}

_CLAIMED: set[Path] = set()


def hydra_own(entry: Path) -> bool:
    """Whether a folder entry is what Hydra makes before an app starts: ``.hydra/`` or a job log."""
    return entry.name == ".hydra" or (entry.is_file() and entry.suffix == ".log")


def occupants(run_dir: str | Path) -> list[str]:
    """What a folder holds besides Hydra's own record and log (sorted names, ``/`` after folders)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        return []
    return sorted(p.name + ("/" if p.is_dir() else "") for p in run_dir.iterdir() if not hydra_own(p))


def folder_kind(run_dir: str | Path) -> str | None:
    """The kind of run a folder holds (a key of :data:`APPS`), from its run record, else from its epoch
    checkpoints, else from the keys of its ``config.json``; None when it is no run folder of ours."""
    run_dir = Path(run_dir)
    try:
        kind = json.loads((run_dir / RUN_RECORD).read_text()).get("kind")
        if kind in APPS:
            return kind
    except (OSError, ValueError, AttributeError):
        pass
    for kind in APPS:
        if any((run_dir / "checkpoints").glob(f"{kind}_epoch_*.pt")):
            return kind
    try:
        saved = json.loads((run_dir / "config.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(saved, dict):
        return None
    for key in ("baseline", "probe", "agent"):
        if key in saved:
            return key
    return "saliency" if "saliency" in saved and "epochs" in saved else None


def occupied_message(run_dir: Path, held: list[str], kind: str) -> str:
    shown = ", ".join(held[:8]) + (f" and {len(held) - 8} more" if len(held) > 8 else "")
    found = folder_kind(run_dir)
    if found == kind:
        advice = f"it is a {APPS[kind]} run: continue it with resume={run_dir}, or start this run in another folder"
    elif found is not None:
        advice = f"it is a {APPS[found]} run; start this run in another folder"
    else:
        advice = "start this run in another folder (nothing there is overwritten)"
    return (f"the run folder {run_dir} is not empty (it holds {shown}): a run starts only in an absent or empty "
            f"folder; {advice}")


def claim_run_folder(run_dir: str | Path, kind: str, hand_over: bool = False) -> None:
    """Refuse to start a new ``kind`` run in ``run_dir`` unless it is absent or empty but for Hydra's record.
    Collective under torchrun: rank 0 looks, every process raises alike.

    ``hand_over``: an app claims the folder before it opens TensorBoard there, and hands the claim to the run it
    starts, whose own claim then takes it instead of looking again (once: a later run there is looked at)."""
    run_dir = Path(run_dir)
    if run_dir.resolve() in _CLAIMED:
        _CLAIMED.discard(run_dir.resolve())
        return
    here = distributed.world()
    problem = None
    if here.main:
        if run_dir.exists() and not run_dir.is_dir():
            problem = f"the run folder {run_dir} is a file; give hydra.run.dir a folder"
        elif held := occupants(run_dir):
            problem = occupied_message(run_dir, held, kind)
    if here.distributed:
        problem = distributed.broadcast(problem)
    if problem:
        raise PreflightError([problem])
    if hand_over:
        _CLAIMED.add(run_dir.resolve())


def launch_record(device, started: str | None = None) -> dict:
    """This launch: when, the command line, the processes and their devices, versions and machine (collective
    under torchrun: every process gives its device)."""
    import numpy
    import torch

    here = distributed.world()
    devices = distributed.all_gather(str(device)) if here.distributed else [str(device)]
    backend = None
    if here.distributed:
        import torch.distributed as dist

        backend = dist.get_backend()
    return {"started": started or datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
            "command": shlex.join([Path(sys.argv[0]).name, *sys.argv[1:]]) if sys.argv and sys.argv[0] else None,
            "cwd": os.getcwd(), "world_size": here.size, "backend": backend, "devices": devices,
            "python": platform.python_version(), "torch": torch.__version__, "numpy": numpy.__version__,
            "code_version": code_version(), "machine": machine_info(device if str(device) != "auto" else "cpu")}


def write_run_record(run_dir: str | Path, kind: str, device, resumed: bool) -> None:
    """Add this launch to ``run.json`` (a new one for a new run); rank 0 writes, every process takes part."""
    run_dir = Path(run_dir)
    launch = launch_record(device)
    if not distributed.world().main:
        return
    record = {"app": APPS[kind], "kind": kind, "launches": []}
    path = run_dir / RUN_RECORD
    if resumed and path.is_file():
        try:
            record = json.loads(path.read_text())
        except ValueError:
            pass  # a damaged record is replaced; the checkpoints hold what the run needs
    record.setdefault("launches", []).append({**launch, "resume": resumed})
    atomic_write_text(path, json.dumps(record, indent=2))
