"""numba, imported for lfd's kernel modules without its start-up costs that loading needs not.

Every kernel module imports numba through here (``from conversion._numba_loading import
numba``). numba loads its registries before a compilation and, unless lfd's lean load
below applies, before a load from the cache; that imports ``numba.np.arraymath``, which probes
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
:func:`defer_blas_probe_to_registry_load` runs it just before numba loads its registries,
so a process that only loads cached kernels never imports ``numba.np.arraymath``.

:func:`lean_cache_loads` makes lfd's own kernels (functions of the ``conversion``,
``calibration`` and ``lfd`` packages) load from numba's cache without the registry
refresh numba does first (numba 0.68 ``numba/core/caching.py``: ``Cache.load_overload``
calls ``target_context.refresh()``). That refresh imports and installs every typing and
lowering registry (~250), which only a compilation uses; loading cached machine code
needs the runtime (NRT) symbols linked, which ``rtsys.initialize`` does. Measured on a
2-core EPYC with ``time.process_time``: the first two kernel loads of a process took
0.24 s of CPU, 0.07 s without the refresh. A cache miss compiles as before (numba's
compiler refreshes the registries itself, ``CompilerBase.__init__``), and functions of
other packages in the process load exactly as numba loads them. The first call of one of
lfd's kernels also skips numba's scan of the installed packages for numba extensions
(``entrypoints.init_all``, 0.01 s): the kernels use none, and a compilation still runs it.
While one of lfd's kernels loads, the environments of numba's own helper functions in its
cached code (``np.empty``'s, the ufunc loops') are rebuilt without importing the numba
module each belongs to (``numba.core.environment._rebuild_env`` imports it to take its
``__dict__`` as the environment's globals: ``numba.np.arrayobj``, ``numba.np.npyimpl``
and the string support they import, 0.04 s of CPU). Only object-mode code reads an
environment's globals (numba 0.68 ``numba/core/pylowering.py``); nopython code, all that
lfd's kernels hold, reads its constants, which are rebuilt as before. Such an environment
is not kept in numba's table of environments, so a later compilation makes its own.

Public API
----------
- ``numba``: the numba module (re-exported)
- :func:`defer_blas_probe` ``() -> bool``
- :func:`defer_blas_probe_to_registry_load` ``() -> bool``
- :func:`lean_cache_loads` ``() -> bool``
"""

from __future__ import annotations

import sys
import threading
from importlib.util import find_spec
from typing import Any

import numba

__all__ = ["defer_blas_probe", "defer_blas_probe_to_registry_load", "lean_cache_loads", "numba"]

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


#: Packages whose kernels load without the registry refresh (lfd's own import packages).
LEAN_PACKAGES: tuple[str, ...] = ("conversion", "calibration", "lfd")


def _is_ours(py_func: Any) -> bool:
    module = getattr(py_func, "__module__", None) or ""
    return module.split(".", 1)[0] in LEAN_PACKAGES


#: Set while one of lfd's kernels loads from the cache (per thread).
_loading_ours = threading.local()


def _lean_rebuild_env(numbas_rebuild: Any) -> Any:
    """numba's ``_rebuild_env``, but for a numba module not yet imported while ours load."""
    from numba.core import environment

    def rebuild_env(modname: str, consts: Any, env_name: str) -> Any:
        known = environment.lookup_environment(env_name)
        if known is not None:
            return known
        if (
            not getattr(_loading_ours, "active", False)
            or modname in sys.modules
            or not (modname or "").startswith("numba.")
        ):
            return numbas_rebuild(modname, consts, env_name)
        env = environment.Environment({"__name__": modname})  # globals: object mode only
        env.consts[:] = consts
        env.env_name = env_name
        return env

    rebuild_env._lfd_lean = True  # type: ignore[attr-defined]
    # Pickles refer to it by this name (Environment.__reduce__), as to numba's own: the
    # cache files written stay the same bytes, loadable by a process without lfd.
    rebuild_env.__module__ = numbas_rebuild.__module__
    rebuild_env.__qualname__ = numbas_rebuild.__qualname__
    rebuild_env.__name__ = numbas_rebuild.__name__
    return rebuild_env


def lean_cache_loads() -> bool:
    """Load lfd's cached kernels without numba's registry refresh; idempotent.

    Returns
    -------
    bool
        True when this call installed the lean load; False when it was already there.
    """
    from numba.core.caching import Cache

    numbas_load = Cache.load_overload
    if getattr(numbas_load, "_lfd_lean", False):
        return False

    def load_overload(self: Any, sig: Any, target_context: Any) -> Any:
        if not _is_ours(getattr(self, "_py_func", None)):
            return numbas_load(self, sig, target_context)
        from numba.core.runtime import nrt

        nrt.rtsys.initialize(target_context)  # the NRT symbols cached code links against
        outer, _loading_ours.active = getattr(_loading_ours, "active", False), True
        try:
            with self._guard_against_spurious_io_errors():
                return self._load_overload(sig, target_context)
        finally:
            _loading_ours.active = outer

    load_overload._lfd_lean = True  # type: ignore[attr-defined]
    load_overload.__doc__ = numbas_load.__doc__
    Cache.load_overload = load_overload  # type: ignore[method-assign]

    from numba.core.dispatcher import Dispatcher

    numbas_hook = Dispatcher._compilation_chain_init_hook

    def chain_init_hook(self: Any) -> None:
        # The first call of every dispatcher scans the installed packages' entry points
        # for numba extensions (0.01 s); lfd's kernels use none, and a compilation loads
        # them anyway (CPUContext.load_additional_registries calls init_all).
        if not _is_ours(getattr(self, "py_func", None)):
            numbas_hook(self)

    Dispatcher._compilation_chain_init_hook = chain_init_hook  # type: ignore[method-assign]

    from numba.core import environment

    if not getattr(environment._rebuild_env, "_lfd_lean", False):
        # Pickles name it (``Environment.__reduce__``), so unpickling finds this one.
        environment._rebuild_env = _lean_rebuild_env(environment._rebuild_env)
    return True


def defer_blas_probe_to_registry_load() -> bool:
    """Run :func:`defer_blas_probe` just before numba first loads its registries; idempotent.

    numba imports ``numba.np.arraymath`` when it loads its registries
    (``CPUContext.load_additional_registries``: before a compilation, never for a lean
    cache load), so a process that only loads cached kernels does not import it at all
    (0.05 s of CPU).

    Returns
    -------
    bool
        True when this call installed the hook; False when it was already there.
    """
    from numba.core.cpu import CPUContext

    numbas_load = CPUContext.load_additional_registries
    if getattr(numbas_load, "_lfd_blas_deferred", False):
        return False

    def load_additional_registries(self: Any) -> Any:
        defer_blas_probe()
        return numbas_load(self)

    load_additional_registries._lfd_blas_deferred = True  # type: ignore[attr-defined]
    load_additional_registries.__doc__ = numbas_load.__doc__
    CPUContext.load_additional_registries = load_additional_registries  # type: ignore[method-assign]
    return True


#: numba releases whose internals the hooks above were read against (checked: 0.68.1). On
#: any other numba the hooks stay out and numba loads as usual (a slower start, same results).
KNOWN_NUMBA = ((0, 60), (0, 68))


def numba_internals_known() -> bool:
    """Whether the installed numba has the internals the lean loads replace."""
    import numba
    from numba.core import caching, cpu, dispatcher, environment

    try:
        version = tuple(int(part) for part in numba.__version__.split(".")[:2])
    except ValueError:
        return False
    return (
        KNOWN_NUMBA[0] <= version <= KNOWN_NUMBA[1]
        and all(
            hasattr(caching.Cache, name)
            for name in ("load_overload", "_load_overload", "_guard_against_spurious_io_errors")
        )
        and hasattr(dispatcher.Dispatcher, "_compilation_chain_init_hook")
        and hasattr(environment, "_rebuild_env")
        and hasattr(environment, "lookup_environment")
        and hasattr(cpu.CPUContext, "load_additional_registries")
    )


if numba_internals_known():
    defer_blas_probe_to_registry_load()
    lean_cache_loads()
