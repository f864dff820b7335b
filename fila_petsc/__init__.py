"""fila_petsc: steady states, periodic orbits and continuation of active elastic filaments.

Layers (each a subpackage): model (the filament: parameters, mobility, right-hand side),
integrate (the geometric BDF steppers of orders 2 to 6 and the time-T map), io (HDF5 results), cli
(the `fila` command); fila_petsc.open and fila_petsc.run (api.py) for Python use. The compiled core
(_core.c) factorises with the LAPACK linalg.py finds.
"""
__version__ = "0.1.0"

# first: the BLAS thread policy and the core's LAPACK (linalg.py), before anything here loads numpy
from . import linalg  # noqa: F401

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
