"""The one numba decorator of the library's compiled formulas and kernel.

* ``cache=True``: compiled code is kept on disk (about 1 s to compile once, about 0.3 s to load),
  so the lab starts quickly after its first run. numba needs a *writable* place for it: the
  ``NUMBA_CACHE_DIR`` directory, ``__pycache__`` beside the sources, or the user's cache
  directory. When none is writable (``docker run --read-only``, another UID, a read-only
  site-packages), decorating with ``cache=True`` would raise numba's ``RuntimeError: cannot cache
  function ... no locator available`` at import. :func:`_choose_cache` then points numba at this
  user's private directory under the temporary directory, or, when even that cannot be written,
  compiles without a cache; it logs one line saying which.
* A read-only ``NUMBA_CACHE_DIR`` (the Docker image's, compiled at build time, under
  ``docker run --read-only --tmpfs /tmp`` or another ``--user``) is not wasted: its index (``.nbi``)
  and object code (``.nbc``) files are copied into that private directory first, so the kernels
  load instead of compiling again (a copy is far cheaper than compiling: docs/performance.md).
  numba's notes on caching say the contents of a cache directory may be shared and
  reused elsewhere, and that an entry whose source or CPU does not match is not loaded; the files
  are copied whole, never parsed here.
* ``nogil=True``: two sessions of the lab can simulate on two cores at once.
* ``error_model="numpy"``: a division by zero gives inf or nan, as in numpy, instead of raising
  from compiled code; the kernel turns a non-finite state or torque into a clear end-of-run
  reason, so no exception escapes ``simulate``. (It also drops a zero test from every division.)
"""

from __future__ import annotations

import logging
import os
import shutil
import stat
import tempfile
import time
from collections.abc import Callable
from typing import Any

from numba import config as numba_config
from numba import njit

__all__ = ["compiled", "uncompiled", "JIT_OPTIONS", "CACHE_FALLBACK"]

_log = logging.getLogger(__name__)


def _probe() -> int:  # pragma: no cover - only decorated, never run
    """A function of this package's directory: numba finds a cache place for it or for none."""
    return 0


def _cache_is_available() -> bool:
    """Whether numba has a writable cache place for functions defined beside this file."""
    try:
        njit(cache=True)(_probe)
    except RuntimeError:  # numba's "cannot cache function ... no locator available"
        return False
    return True


_NO_CACHE = "numba has no writable cache directory, not even a temporary one; compiling without a cache"


def _private_temp_dir() -> str | None:
    """This user's own cache directory under the temporary directory, or ``None``.

    It is reused across starts. numba's cache files are pickles, so the directory must be a real
    directory owned by this user that nobody else can write; a path someone else prepared is refused.
    """
    uid = os.getuid()
    try:
        path = os.path.join(tempfile.gettempdir(), f"wmr-lab-numba-{uid}")
        os.makedirs(path, mode=0o700, exist_ok=True)
        info = os.lstat(path)
    except OSError:  # no writable temporary directory either
        return None
    if not stat.S_ISDIR(info.st_mode) or info.st_uid != uid or info.st_mode & 0o022:
        return None
    return path


#: The files of a numba cache directory (numba's notes on caching): one index per function, one
#: object-code file per compiled signature. Only these are copied from a read-only cache.
_CACHE_FILES = (".nbi", ".nbc")


def _seed(source: str, dest: str) -> int:
    """Copy the cache files of ``source`` that ``dest`` lacks into ``dest``; how many were copied.

    A file already in ``dest`` is kept (it may be newer: numba adds signatures to its index). Each
    copy lands under its final name in one rename, so a process starting at the same time never
    reads half a file. Symbolic links are not followed.
    """
    copied = 0
    for root, _dirs, files in os.walk(source):
        target_dir = os.path.normpath(os.path.join(dest, os.path.relpath(root, source)))
        os.makedirs(target_dir, mode=0o700, exist_ok=True)
        for name in files:
            src = os.path.join(root, name)
            target = os.path.join(target_dir, name)
            if not name.endswith(_CACHE_FILES) or os.path.islink(src) or os.path.lexists(target):
                continue
            partial = f"{target}.{os.getpid()}.partial"
            try:
                shutil.copyfile(src, partial)
                os.replace(partial, target)
            except OSError:
                if os.path.lexists(partial):
                    os.unlink(partial)
                raise
            copied += 1
    return copied


def _choose_cache() -> tuple[bool, str | None]:
    """``(cache, fallback)``: whether to cache, and the one-line reason when not numba's usual place."""
    if _cache_is_available():
        return True, None
    configured = numba_config.CACHE_DIR  # type: ignore[attr-defined]  # NUMBA_CACHE_DIR, read-only here
    path = _private_temp_dir()
    if path is not None:
        seeded = ""
        if configured and os.path.isdir(configured) and os.path.realpath(configured) != os.path.realpath(path):
            started = time.perf_counter()
            try:
                copied = _seed(configured, path)
            except OSError as exc:  # an unreadable file, a full temporary directory: start without it
                seeded = f", without the compiled code of {configured} ({exc.strerror or exc})"
            else:
                ms = (time.perf_counter() - started) * 1e3
                seeded = f", starting from a copy of {configured} ({copied} files copied in {ms:.0f} ms)"
        numba_config.CACHE_DIR = path  # type: ignore[attr-defined]  # numba.config sets its names at run time
        if _cache_is_available():
            # Also in the environment: numba re-reads it when any NUMBA_ variable changes, and the
            # lab's run worker (a spawned process) then uses the same copy.
            os.environ["NUMBA_CACHE_DIR"] = path
            return True, f"numba has no writable cache directory; caching compiled code in {path} instead{seeded}"
    numba_config.CACHE_DIR = ""  # type: ignore[attr-defined]  # numba.config sets its names at run time
    return False, _NO_CACHE


#: Set in the environment of the lab's run worker (app/server/run_process.py): the fallback below is
#: then logged at debug, as the server has said it already.
WORKER_ENV = "WMR_RUN_WORKER"

_cache, CACHE_FALLBACK = _choose_cache()
if CACHE_FALLBACK:  # said once: the lab's run worker leaves it to the server
    _log.log(logging.DEBUG if os.environ.get(WORKER_ENV) else logging.WARNING, CACHE_FALLBACK)

#: The options of every compiled function; ``CACHE_FALLBACK`` is the logged reason when ``cache``
#: is not numba's usual place (``None`` when it is).
JIT_OPTIONS: dict[str, Any] = {"cache": _cache, "nogil": True, "error_model": "numpy"}

compiled = njit(**JIT_OPTIONS)


def uncompiled(function: Callable[..., Any]) -> Callable[..., Any]:
    """The plain Python source of a compiled formula (it runs on whole numpy arrays).

    ``function.py_func`` for a numba dispatcher; the function itself under ``NUMBA_DISABLE_JIT=1``,
    where numba hands back plain functions.
    """
    return getattr(function, "py_func", function)
