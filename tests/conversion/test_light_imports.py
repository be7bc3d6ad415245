"""Importing the package, the interlacer registry or the CLI help loads no heavy module."""

from __future__ import annotations

import subprocess
import sys

import pytest


def _loaded_after(code: str) -> set[str]:
    loaded = "' '.join(m for m in ('numpy', 'cv2', 'numba') if m in sys.modules)"
    probe = f"{code}\nimport sys\nprint('LOADED:', {loaded})"
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True
    )
    last = result.stdout.strip().splitlines()[-1]  # after any help text
    assert last.startswith("LOADED:")
    return set(last.split()[1:])


def test_package_import_is_light() -> None:
    assert _loaded_after("import conversion") == set()


def test_interlacer_loads_numba_only_when_it_runs() -> None:
    assert "numba" not in _loaded_after("import conversion.interlace")


@pytest.mark.parametrize("argv", [["interlace", "--help"], ["bench", "interlace", "--help"]])
def test_cli_help_is_light(argv: list[str]) -> None:
    code = f"from lfd.cli import main\nmain({argv!r})"
    assert _loaded_after(code) == set()


def test_kernel_load_skips_scipys_blas_and_keeps_numbas_check() -> None:
    # A kernel runs (compile or cache load) without importing scipy.linalg (0.2 s of a
    # cold `lfd convert`); numba's own ensure_blas is back in place, and a jitted np.dot
    # still gets BLAS from SciPy.
    code = """
import sys
import numpy as np
from conversion.interlace import _kernels
flat = np.arange(12, dtype=np.uint8)
out = np.empty((1, 2, 3), np.uint8)
offsets = np.zeros(1, np.int64)
_kernels.gather_nearest(flat, np.zeros((1, 2, 3), np.uint8), offsets,
                        np.array([0, 3], np.int64), offsets, out)
assert out.reshape(-1).tolist() == [0, 1, 2, 3, 4, 5], out
print('SCIPY_LINALG_AFTER_KERNEL:', 'scipy.linalg' in sys.modules)
from numba.np import arraymath, linalg
assert arraymath.ensure_blas is linalg.ensure_blas
assert arraymath._HAVE_BLAS
import numba
dot = numba.njit(lambda a, b: np.dot(a, b))
assert dot(np.ones(3), np.ones(3)) == 3.0
print('SCIPY_LINALG_AFTER_DOT:', 'scipy.linalg' in sys.modules)
"""
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300
    )
    assert "SCIPY_LINALG_AFTER_KERNEL: False" in result.stdout
    assert "SCIPY_LINALG_AFTER_DOT: True" in result.stdout
