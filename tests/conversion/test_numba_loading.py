"""Every kernel module takes numba through ``conversion._numba_loading`` (no BLAS probe)."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

#: Modules that define numba kernels; each must import numba through the loader.
KERNEL_MODULES = [
    "conversion/interlace/_kernels.py",
    "conversion/render/_kernels.py",
    "calibration/_lens_kernel.py",
]


def _run(code: str, env: dict[str, str] | None = None) -> str:
    """Run ``code`` in a new Python process from the repository; its stdout."""
    result = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
        cwd=ROOT,
        env=env,
    )
    return result.stdout


@pytest.mark.parametrize("relative", KERNEL_MODULES)
def test_kernel_module_imports_numba_only_through_the_loader(relative: str) -> None:
    tree = ast.parse((ROOT / relative).read_text(encoding="utf-8"))
    direct = [
        node.lineno
        for node in ast.walk(tree)
        if (isinstance(node, ast.Import) and any(a.name.startswith("numba") for a in node.names))
        or (isinstance(node, ast.ImportFrom) and (node.module or "").startswith("numba"))
    ]
    assert direct == [], f"{relative} imports numba directly on lines {direct}"
    assert "from conversion._numba_loading import numba" in (ROOT / relative).read_text()


def test_calibration_kernel_runs_without_scipys_blas() -> None:
    # The lens kernel of the calibration simulator, run for real (cache load or compile),
    # leaves scipy.linalg unimported: the probe numba runs at target set-up is deferred.
    code = """
import sys
import numpy as np
from calibration._lens_kernel import apply_response_kernel
weight = np.ones((1, 2, 3), np.float32)
sub_bin = np.array([[[0, 1, 2], [0, 1, 2]]], np.int32)
pattern = np.array([[[10, 20, 30], [40, 50, 60]]], np.uint8)
lut = np.arange(256, dtype=np.float64)
out = apply_response_kernel(weight, sub_bin, sub_bin, pattern, lut, 1)
# Bins 0, 1, 2 each sum the two pixels' subpixels of that channel.
assert out.reshape(-1).tolist() == [50.0, 70.0, 90.0] * 2, out
print('SCIPY_LINALG:', 'scipy.linalg' in sys.modules)
"""
    assert "SCIPY_LINALG: False" in _run(code)


#: Imported by numba's registry refresh (``load_additional_registries``), not by ``import numba``.
REGISTRY_MODULE = "numba.np.polynomial.polynomial_core"

LEAN_LOAD = """
import sys
import numpy as np
from conversion.interlace import _kernels
out = np.empty((2, 3), np.uint8)
_kernels.gather_indexed(np.arange(10, 20, dtype=np.uint8),
                        np.array([[9, 0, 4], [1, 1, 8]], np.uint32), out)
assert out.tolist() == [[19, 10, 14], [11, 11, 18]], out
from numba.core import entrypoints
print('REFRESHED_AFTER_OURS:', {module!r} in sys.modules)
print('EXTENSIONS_AFTER_OURS:', entrypoints._already_initialized)
import foreign_kernel
assert foreign_kernel.twice(np.arange(3.0)).tolist() == [0.0, 2.0, 4.0]
print('REFRESHED_AFTER_FOREIGN:', {module!r} in sys.modules)
print('EXTENSIONS_AFTER_FOREIGN:', entrypoints._already_initialized)
import numba
assert numba.njit(lambda a: a + 1)(1) == 2  # a compilation still works in the process
"""

FOREIGN_KERNEL = """
from conversion._numba_loading import numba

@numba.njit(cache=True)
def twice(a):
    return a * 2
"""


def test_our_cached_kernels_load_without_the_registry_refresh(tmp_path: Path) -> None:
    # Second process: both kernels come from the cache. Ours loads without numba's
    # registry refresh and extension scan; a cached function of another package still
    # gets numba's own load.
    (tmp_path / "foreign_kernel.py").write_text(FOREIGN_KERNEL, encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    code = LEAN_LOAD.format(module=REGISTRY_MODULE)
    _run(code, env)  # the first run may compile (and write the caches)
    stdout = _run(code, env)
    assert "REFRESHED_AFTER_OURS: False" in stdout
    assert "REFRESHED_AFTER_FOREIGN: True" in stdout
    # numba's scan for extensions: skipped for lfd's kernels, run for the foreign one.
    assert "EXTENSIONS_AFTER_OURS: False" in stdout
    assert "EXTENSIONS_AFTER_FOREIGN: True" in stdout


def test_a_compilation_defers_the_blas_probe_and_keeps_numbas_check() -> None:
    # A function compiled in the process (numba loads its registries then) imports no
    # scipy.linalg; one that uses BLAS still gets it, through numba's own ensure_blas.
    code = """
import sys
import numpy as np
from conversion._numba_loading import numba
assert 'numba.np.arraymath' not in sys.modules  # nothing loaded it yet
assert numba.njit(lambda a: a.sum())(np.ones(3)) == 3.0
print('SCIPY_LINALG_AFTER_COMPILE:', 'scipy.linalg' in sys.modules)
from numba.np import arraymath, linalg
assert arraymath.ensure_blas is linalg.ensure_blas and arraymath._HAVE_BLAS
assert numba.njit(lambda a, b: np.dot(a, b))(np.ones(3), np.ones(3)) == 3.0
print('SCIPY_LINALG_AFTER_DOT:', 'scipy.linalg' in sys.modules)
"""
    stdout = _run(code)
    assert "SCIPY_LINALG_AFTER_COMPILE: False" in stdout
    assert "SCIPY_LINALG_AFTER_DOT: True" in stdout


#: A cached function of another package whose machine code holds numba's np.zeros helper.
FOREIGN_ALLOCATING_KERNEL = """
from conversion._numba_loading import numba
import numpy as np

@numba.njit(cache=True)
def ramp(n):
    out = np.zeros(n)
    for i in range(n):
        out[i] = i
    return out
"""

ENVIRONMENTS = """
import sys
import numpy as np
from conversion.pipeline import convert
result = convert(np.zeros((40, 30, 3), np.uint8), depth=np.ones((40, 30), np.float32),
                 depth_kind="metric", views=4)
assert result.panel.shape == (2048, 1536, 3)
print('ARRAYOBJ_AFTER_OURS:', 'numba.np.arrayobj' in sys.modules)
import foreign_allocating
assert foreign_allocating.ramp(4).tolist() == [0.0, 1.0, 2.0, 3.0]
print('ARRAYOBJ_AFTER_FOREIGN:', 'numba.np.arrayobj' in sys.modules)
import numba
# A compilation after the lean loads makes its own environments.
assert numba.njit(lambda n: np.zeros(n).sum() + n)(3) == 3.0
"""


def test_our_kernels_environments_load_without_numbas_helper_modules(tmp_path: Path) -> None:
    (tmp_path / "foreign_allocating.py").write_text(FOREIGN_ALLOCATING_KERNEL, encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    _run(ENVIRONMENTS, env)  # the first run may compile (and write the caches)
    stdout = _run(ENVIRONMENTS, env)
    assert "ARRAYOBJ_AFTER_OURS: False" in stdout
    assert "ARRAYOBJ_AFTER_FOREIGN: True" in stdout


def test_the_hooks_stay_out_on_a_numba_they_were_not_read_against(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import numba as real_numba
    from numba.core import environment

    from conversion import _numba_loading

    assert _numba_loading.numba_internals_known()  # the installed numba: the hooks are in
    monkeypatch.setattr(real_numba, "__version__", "0.99.0")
    assert not _numba_loading.numba_internals_known()
    monkeypatch.setattr(real_numba, "__version__", "0.68.1")
    monkeypatch.delattr(environment, "_rebuild_env")
    assert not _numba_loading.numba_internals_known()
