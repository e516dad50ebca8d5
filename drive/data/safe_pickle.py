"""Read a pickle that should hold only numbers (a numpy array, a list of them, nested lists of floats) without
running anything else: unpickling can call any importable function, so a downloaded ``.pkl`` is opened with an
unpickler that resolves only the few numpy names an array's pickle needs and refuses every other one."""

from __future__ import annotations

import codecs
import pickle
from pathlib import Path

import numpy as np

from .errors import DatasetError


def _allowed_object(module: str, name: str):
    """The object a pickle names as ``module.name`` (numpy 1 and 2 spell the core module differently)."""
    if module == "_codecs":
        return codecs.encode
    core = getattr(np, "_core", None) or np.core
    if name in ("_reconstruct", "scalar"):
        return getattr(core.multiarray, name)
    if name == "_frombuffer":
        return core.numeric._frombuffer
    return getattr(np, name)


#: (module, name) pairs a plain ndarray's pickle refers to, under numpy 1 and numpy 2 and pickle protocols 0-5.
ALLOWED = frozenset({
    ("numpy.core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"), ("numpy._core.multiarray", "scalar"),
    ("numpy.core.numeric", "_frombuffer"), ("numpy._core.numeric", "_frombuffer"),
    ("numpy", "ndarray"), ("numpy", "dtype"),
    ("_codecs", "encode"),  # protocols 0-2 store bytes as a str encoded back to latin-1
})


class ArrayUnpickler(pickle.Unpickler):
    """An unpickler that builds only numpy arrays, numpy scalars and plain containers of numbers."""

    def __init__(self, file, path: Path | str):
        super().__init__(file)
        self.path = path

    def find_class(self, module: str, name: str):
        if (module, name) in ALLOWED:
            return _allowed_object(module, name)
        raise DatasetError(self.path, f"refused to unpickle {module}.{name}: the file should hold only a numpy array "
                                      "(or lists of arrays or numbers), and loading other objects can run code")

    def persistent_load(self, pid):
        raise DatasetError(self.path, "refused to unpickle a persistent reference")


def load_array_pickle(path: Path | str) -> np.ndarray:
    """The float32 array a ``.pkl`` file holds (a numpy array, or lists of them or of numbers, made rectangular by
    ``np.asarray``), read with :class:`ArrayUnpickler`; anything else is a :class:`DatasetError` naming the file."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(path, "file not found")
    try:
        with path.open("rb") as file:
            value = ArrayUnpickler(file, path).load()
    except DatasetError:
        raise
    except Exception as err:  # a truncated or corrupt pickle raises many kinds of error; none may escape unnamed
        raise DatasetError(path, f"not a readable pickle: {type(err).__name__}: {err}") from None
    try:
        array = np.asarray(value, dtype=np.float32)
    except (TypeError, ValueError) as err:
        raise DatasetError(path, f"holds a {type(value).__name__} that is not a rectangular array of numbers: "
                                 f"{err}") from None
    return array
