"""The one error type of the data layer: it always names the file, and the line where there is one."""

from __future__ import annotations

from pathlib import Path


class DatasetError(ValueError):
    """A dataset file is missing, unreadable or inconsistent.

    ``str(err)`` reads ``path:line: what is wrong`` (or ``path: what is wrong``), the same shape as the lines of
    ``drive-data validate``, so a message can be pasted into an editor's "go to".
    """

    def __init__(self, path: str | Path, message: str, line: int | None = None):
        self.path = str(path)
        self.line = line
        self.message = message
        where = self.path if line is None else f"{self.path}:{line}"
        super().__init__(f"{where}: {message}")
