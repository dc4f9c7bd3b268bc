"""The one numba decorator of the library's compiled formulas and kernel.

* ``cache=True``: compiled code is kept on disk beside the sources (about 1 s to compile once,
  about 0.3 s to load), so the lab starts quickly after its first run.
* ``nogil=True``: two sessions of the lab can simulate on two cores at once.
* ``error_model="numpy"``: a division by zero gives inf or nan, as in numpy, instead of raising
  from compiled code; the kernel turns a non-finite state or torque into a clear end-of-run
  reason, so no exception escapes ``simulate``. (It also drops a zero test from every division.)
"""

from __future__ import annotations

from numba import njit

__all__ = ["compiled", "uncompiled", "JIT_OPTIONS"]

JIT_OPTIONS = {"cache": True, "nogil": True, "error_model": "numpy"}

compiled = njit(**JIT_OPTIONS)


def uncompiled(function):
    """The plain Python source of a compiled formula (it runs on whole numpy arrays).

    ``function.py_func`` for a numba dispatcher; the function itself under ``NUMBA_DISABLE_JIT=1``,
    where numba hands back plain functions.
    """
    return getattr(function, "py_func", function)
