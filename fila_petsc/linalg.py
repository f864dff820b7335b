"""The LAPACK behind the compiled core's dense LU and Cholesky factorisations.

The one PETSc links, reached through petsc4py's compiled module (loaded as a library, PETSc not
initialised), so that a run holds one BLAS and needs no build-time LAPACK; else the system's
liblapack. The core installs dgetrf and dpotrf only after they factorised test matrices as its own
loops do (which also refuses a LAPACK with 64-bit integers); without one it keeps the loops.
Measured (docs/benchmarks.md): OpenBLAS's dgetrf at n = 120 about twice as fast as the loop, with one
BLAS thread, which fila_petsc/__init__.py asks for.
"""
import ctypes
import ctypes.util

from . import _core
from .petsc_env import petsc_extension


def _candidates():
    ext = petsc_extension()
    if ext:
        yield ext
    for name in ("lapack", "openblas"):
        found = ctypes.util.find_library(name)
        if found:
            yield found


def routines(path):
    """The addresses of dgetrf_ and dpotrf_ in the library at path (OSError, AttributeError if absent)."""
    lib = ctypes.CDLL(path)
    return tuple(ctypes.cast(getattr(lib, name), ctypes.c_void_p).value for name in ("dgetrf_", "dpotrf_"))


def connect():
    """Hand the core the first candidate's dgetrf_ and dpotrf_ that pass its check; returns the library's
    path, or "built-in" when none does."""
    for path in _candidates():
        try:
            addresses = routines(path)
        except (OSError, AttributeError):
            continue
        if _core.set_lapack(*addresses):
            return path
    _core.set_lapack(0, 0)
    return "built-in"


LAPACK = connect()
