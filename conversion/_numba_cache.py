"""Where numba keeps the compiled kernels, so a read-only install still starts.

The kernels are compiled with ``cache=True``. Numba stores that cache next to the source
(``__pycache__``), else in its user-wide cache (``$XDG_CACHE_HOME/numba`` or
``~/.cache/numba``); when neither is writable, as for a kiosk service user with a
read-only HOME running a read-only install, decorating a kernel raises ``RuntimeError:
cannot cache function ...`` and the import fails.

:func:`configure_numba_cache` runs before any kernel module is imported (from
``conversion/__init__.py`` and ``calibration/__init__.py``). It changes nothing when the
user set ``NUMBA_CACHE_DIR`` or when one of numba's own places is writable. Otherwise it
sets ``NUMBA_CACHE_DIR`` (numba reads it when it is imported) to the first writable of:

1. lfd's user cache dir, ``platformdirs.user_cache_dir("lfd")/numba``;
2. ``<tempdir>/lfd-numba-<uid>``, then ``/dev/shm/lfd-numba-<uid>``: a folder of this
   user's that no one else can write (kept until the folder is cleaned: later runs start
   fast);
3. a fresh private temporary folder for this process only, removed at exit (when the
   per-user folder is taken by someone else): the kernels compile anew on every start
   (about 15 s), which one :class:`~lfd.errors.LfdWarning` says.

With nothing writable at all (not even ``/dev/shm``) it returns None and numba refuses
to cache; the kernels would need ``cache=False``, which no real system has needed.

Public API
----------
configure_numba_cache
"""

from __future__ import annotations

import atexit
import os
import shutil
import stat
import sys
import tempfile
import warnings
from pathlib import Path

__all__ = ["configure_numba_cache"]

ENV_VAR = "NUMBA_CACHE_DIR"
_PACKAGE_DIR = Path(__file__).resolve().parent
_chosen: str | None = None
_configured = False


def _writable_dir(path: Path) -> bool:
    """Whether ``path`` exists or can be made, and a file can be created in it."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError:
        return False
    return True


def _private_dir(path: Path) -> bool:
    """Whether ``path`` is (or was just made) a folder of this user's that no one else can write.

    A cache folder another user can write could hand this process compiled code: refuse it.
    """
    try:
        path.mkdir(mode=0o700, exist_ok=True)
        info = path.lstat()
    except OSError:
        return False
    if not stat.S_ISDIR(info.st_mode) or info.st_uid != os.geteuid():
        return False
    if info.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return False
    return _writable_dir(path)


def _numba_user_cache_dir() -> Path:
    # Numba's own user-wide location (numba.misc.appdirs.user_cache_dir("numba") on Linux),
    # worked out without importing numba.
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "numba"


def _numba_has_a_place() -> bool:
    if _writable_dir(_PACKAGE_DIR / "__pycache__"):
        return True
    return sys.platform.startswith("linux") and _writable_dir(_numba_user_cache_dir())


def _set(path: str) -> str:
    os.environ[ENV_VAR] = path
    numba_config = sys.modules.get("numba.core.config")
    if numba_config is not None:
        # numba was imported before lfd (by the host program): it has read the variable.
        numba_config.CACHE_DIR = path  # type: ignore[attr-defined]
    return path


def configure_numba_cache() -> str | None:
    """Make sure the compiled kernels have a writable cache folder; runs once per process.

    Returns
    -------
    str or None
        The folder set in ``NUMBA_CACHE_DIR``, or None when lfd left numba's choice alone
        (the user set it, or numba's own places are writable).

    Warns
    -----
    LfdWarning
        When only a per-process folder could be used (no cache survives this run).
    """
    global _chosen, _configured
    if _configured:
        return _chosen
    _configured = True
    if os.environ.get(ENV_VAR) or _numba_has_a_place():
        return None
    import platformdirs

    user_cache = Path(platformdirs.user_cache_dir("lfd", appauthor=False)) / "numba"
    if _writable_dir(user_cache):
        _chosen = _set(str(user_cache))
        return _chosen
    scratch = [Path(tempfile.gettempdir()), Path("/dev/shm")]
    for base in scratch:
        if _private_dir(base / f"lfd-numba-{os.geteuid()}"):
            _chosen = _set(str(base / f"lfd-numba-{os.geteuid()}"))
            return _chosen
    one_run = None
    for base in scratch:
        try:
            one_run = tempfile.mkdtemp(prefix="lfd-numba-", dir=base)
            break
        except OSError:
            continue
    if one_run is None:
        return None  # nothing writable at all: numba will say "cannot cache function"
    atexit.register(shutil.rmtree, one_run, ignore_errors=True)
    from lfd.errors import LfdWarning

    warnings.warn(
        "no lasting cache folder for the compiled kernels (HOME and the install are "
        "read-only, the per-user temporary folder is not ours); they compile anew in every "
        f"run; set {ENV_VAR} to a writable folder to keep them",
        LfdWarning,
        stacklevel=2,
    )
    _chosen = _set(one_run)
    return _chosen
