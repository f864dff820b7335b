"""The LAPACK behind the compiled core's dense LU and Cholesky factorisations.

The one PETSc links, reached through petsc4py's compiled module (loaded as a library, PETSc not
initialised), so that a run holds one BLAS and needs no build-time LAPACK; else the system's
liblapack. The core installs dgetrf and dpotrf only after they factorised test matrices as its own
loops do (which also refuses a LAPACK with 64-bit integers); without one it keeps the loops.
One BLAS thread, asked for through the environment (below) before anything of the package loads numpy;
a program that imported numpy first has OpenBLAS's threads already started, so the library is told
directly (unless the user set OPENBLAS_NUM_THREADS): threaded, a 120 x 120 LU took 49 ms instead of
0.2 ms on a busy node.
Measured (scripts/bench_model.py, docs/benchmarks.md): dgetrf 0.19 ms at n = 120.
"""
import ctypes
import ctypes.util
import os

# One BLAS thread per process unless the user says otherwise (before numpy loads BLAS): every dense block
# here is small (at most 6N) and MPI ranks are the parallelism. On a busy 2-core node threaded OpenBLAS
# made a 120 x 120 LU take 8 ms instead of 0.11 ms.
USER_BLAS_THREADS = "OPENBLAS_NUM_THREADS" in os.environ
for _threads in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_threads, "1")

from . import _core  # noqa: E402
from .petsc_env import petsc_extension  # noqa: E402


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


def one_openblas_thread(path):
    """OpenBLAS behind the library at path held to one thread, unless the user chose (no-op elsewhere)."""
    setter = getattr(ctypes.CDLL(path), "openblas_set_num_threads", None)
    if setter is not None and not USER_BLAS_THREADS:
        setter(1)


def connect():
    """Hand the core the first candidate's dgetrf_ and dpotrf_ that pass its check; returns the library's
    path, or "built-in" when none does."""
    for path in _candidates():
        try:
            addresses = routines(path)
        except (OSError, AttributeError):
            continue
        if _core.set_lapack(*addresses):
            one_openblas_thread(path)
            return path
    _core.set_lapack(0, 0)
    return "built-in"


LAPACK = connect()
