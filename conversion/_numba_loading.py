"""numba, imported for lfd's kernel modules without its start-up BLAS probe.

Every kernel module imports numba through here (``from conversion._numba_loading import
numba``). The first kernel call of a process (a compile, or a load from the cache)
initialises numba's CPU target, which imports ``numba.np.arraymath``; that module probes
for BLAS at import time (``_HAVE_BLAS = _check_blas()``, numba 0.68 ``numba/np/arraymath.py``)
by importing ``scipy.linalg.cython_blas``, i.e. all of ``scipy.linalg``: about 0.2 s of
CPU on a 2-core EPYC, 10 % of a cold ``lfd convert``, for kernels that use no BLAS.

:func:`defer_blas_probe` imports ``numba.np.arraymath`` with the probe answered "yes"
when SciPy is installed (the answer the probe would give), and puts numba's own
``ensure_blas`` back afterwards. Numba calls ``ensure_blas`` again whenever it compiles a
function that does use BLAS (``np.dot`` and the ``np.linalg`` functions,
``numba/np/linalg.py``), so such code still imports SciPy and still fails clearly
without it. The one difference: with SciPy installed but broken, jitted ``np.correlate``
/ ``np.convolve`` would fail to compile instead of using numba's plain inner product.
Without SciPy nothing is changed (the probe is quick and answers "no").

Public API
----------
- ``numba``: the numba module (re-exported)
- :func:`defer_blas_probe` ``() -> bool``
"""

from __future__ import annotations

import sys
from importlib.util import find_spec

import numba

__all__ = ["defer_blas_probe", "numba"]

_ARRAYMATH = "numba.np.arraymath"


def defer_blas_probe() -> bool:
    """Import ``numba.np.arraymath`` without importing SciPy's BLAS; idempotent.

    Returns
    -------
    bool
        True when this call imported it with the probe deferred; False when it was
        already imported, or SciPy is not installed (numba's own probe then runs, fast).
    """
    if _ARRAYMATH in sys.modules or find_spec("scipy") is None:
        return False
    from numba.np import linalg

    probe = linalg.ensure_blas

    def scipy_installed() -> None:
        """Stands in for the import-time probe: SciPy is installed (checked above)."""

    linalg.ensure_blas = scipy_installed
    try:
        from numba.np import arraymath
    finally:
        linalg.ensure_blas = probe
    arraymath.ensure_blas = probe  # later callers get numba's own check
    return True


defer_blas_probe()
