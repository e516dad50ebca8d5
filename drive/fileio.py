"""Files written atomically and read safely, for every part of the package: the name a file is written under
before its rename into place, and torch checkpoint files loaded with ``weights_only=True`` and clear errors."""

from __future__ import annotations

import os
import pickle
from pathlib import Path


def partial_path(path: str | Path) -> Path:
    """Where a file is written before its atomic rename into ``path``: hidden, beside it, named by the writing
    process (two writers never share one) and ending in the same suffix (some writers pick a format from it)."""
    path = Path(path)
    return path.with_name(f".{path.stem}.{os.getpid()}.partial{path.suffix}")


class CheckpointError(ValueError):
    """A checkpoint file is missing, empty, truncated, not a checkpoint of this codebase, or of the wrong kind."""


def load_checkpoint(path: str | Path, map_location="cpu", kind: str | None = None) -> dict:
    """Load a checkpoint written by :func:`save_checkpoint` (tensors and plain Python values only).

    Raises :class:`CheckpointError` naming the file and what is wrong with it: missing, empty, truncated or
    not a torch file, refused by the safe loader, not a dict of this codebase, or (with ``kind``) of another kind.
    """
    import torch  # here, so that importing this module stays light

    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint not found")
    size = path.stat().st_size
    if size == 0:
        raise CheckpointError(f"{path}: empty file (0 bytes), not a checkpoint")
    with path.open("rb") as file:
        if file.read(4) != b"PK\x03\x04":  # torch.save writes a zip archive
            raise CheckpointError(f"{path}: not a readable torch checkpoint ({size} bytes that do not start as "
                                  "torch.save's archive does: another kind of file, or a damaged one)")
    try:
        payload = torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError:
        raise CheckpointError(f"{path}: refused by the safe loader (weights_only=True): it holds objects other "
                              "than tensors and plain values, so it is not a checkpoint of this codebase") from None
    except (RuntimeError, EOFError, OSError, ValueError) as err:
        raise CheckpointError(f"{path}: not a readable torch checkpoint ({size} bytes; truncated or another kind "
                              f"of file): {str(err).splitlines()[0]}") from None
    if not isinstance(payload, dict) or "kind" not in payload:
        raise CheckpointError(f"{path}: a torch file, but not a checkpoint of this codebase (no 'kind' entry)")
    if kind is not None and payload["kind"] != kind:
        raise CheckpointError(f"{path}: a {payload['kind']} checkpoint, where a {kind} checkpoint is needed")
    return payload
