"""Running code under this NumPy with its SIMD sorts switched off, where ``np.argsort`` is the classic introsort.

``NPY_DISABLE_CPU_FEATURES`` (read when NumPy is imported) turns off every optimisation NumPy dispatches at run
time (on x86 among them the AVX2 / AVX-512 sorts of x86-simd-sort), so a subprocess started with it sorts with
the classic ``aquicksort``. The subprocess checks that none of those features is left on before it runs anything.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]

_PRELUDE = """
import sys
import numpy as np
from numpy._core import _multiarray_umath as _umath
_left = [name for name in _umath.__cpu_dispatch__ if _umath.__cpu_features__.get(name)]
assert not _left, f"dispatched CPU features still on: {_left}"
work = sys.argv[1]
"""


def classic_numpy_env() -> dict[str, str]:
    """This process's environment with every run-time dispatched CPU feature of NumPy disabled."""
    from numpy._core import _multiarray_umath as umath

    env = {k: v for k, v in os.environ.items() if k != "NPY_ENABLE_CPU_FEATURES"}
    env["NPY_DISABLE_CPU_FEATURES"] = " ".join(umath.__cpu_dispatch__)
    return env


def run_with_classic_numpy(code: str, work: Path, timeout: float = 120) -> None:
    """Run ``code`` in a fresh interpreter (repository root as working directory) whose NumPy has no SIMD sort;
    ``work`` (a folder, for inputs and outputs) is the variable ``work`` there."""
    done = subprocess.run([sys.executable, "-c", _PRELUDE + code, str(work)], env=classic_numpy_env(), cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, done.stderr[-3000:]


def save_arrays(path: Path, arrays: list[np.ndarray]) -> None:
    """A list of arrays as one ``.npz`` (keys a0, a1, ...)."""
    np.savez(path, **{f"a{i}": a for i, a in enumerate(arrays)})


def load_arrays(path: Path) -> list[np.ndarray]:
    with np.load(path) as data:
        return [data[f"a{i}"] for i in range(len(data.files))]
