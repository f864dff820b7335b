"""fila_petsc: steady states, periodic orbits and continuation of active elastic filaments.

Layers (each a subpackage): model (the filament: parameters, mobility, right-hand side),
integrate (the geometric BDF2 time stepper and the time-T map), io (HDF5 results), cli (the `fila`
command); fila_petsc.open and fila_petsc.run (api.py) for Python use. The compiled core (_core.c)
factorises with the LAPACK linalg.py finds.
"""
import os

__version__ = "0.1.0"

# One BLAS thread per process unless the user says otherwise (before numpy loads BLAS): every dense block
# here is small (at most 6N) and MPI ranks are the parallelism. On a busy 2-core node threaded OpenBLAS
# made a 120 x 120 LU take 8 ms instead of 0.11 ms.
for _threads in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_threads, "1")

from . import linalg  # noqa: E402,F401  (the core's LAPACK, connected once)

from .model.mobility import grand_mobility  # noqa: E402,F401
# not open and run: a star import would shadow the builtin open
__all__ = ["grand_mobility", "__version__"]


def __getattr__(name):
    """fila_petsc.open and fila_petsc.run (api.py), imported on first use: api imports the command line,
    which imports every layer, and those import this package for __version__."""
    if name in ("open", "run", "FilaError"):
        from . import api
        return getattr(api, name)
    raise AttributeError(f"module 'fila_petsc' has no attribute {name!r}")
