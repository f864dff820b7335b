"""fila_petsc: steady states, periodic orbits and continuation of active elastic filaments.

Layers (each a subpackage, docs/architecture.md): model (the filament), integrate (the BDF steppers and
the time-T map), solvers (PETSc/SLEPc), problems, states, spectra, continuation, attractors, io (every
file), drivers (the workflows as calls that return results) and cli (the `fila` command). For Python
use: fila_petsc.ivp, settle, steady, orbit, continue_branch, torus, track_edge, open, load and run
(api.py, docs/python.md). The compiled core (_core.c) factorises with the LAPACK linalg.py finds.
"""
__version__ = "0.1.0"

# first: the BLAS thread policy and the core's LAPACK (linalg.py), before anything here loads numpy
from . import linalg  # noqa: F401

from .model.mobility import grand_mobility  # noqa: E402,F401
# not open and run: a star import would shadow the builtin open
__all__ = ["grand_mobility", "__version__"]


API = ("open", "load", "run", "FilaError", "ivp", "settle", "steady", "orbit", "continue_branch", "torus",
       "track_edge", "FilamentParams", "OrbitSettings", "SpectrumSettings", "TorusSettings", "SolveFailure")


def __getattr__(name):
    """The Python API (api.py: ivp, settle, steady, orbit, continue_branch, torus, track_edge, open, load,
    run, the parameter and settings types), imported on first use: api imports the drivers and the
    command line, which import every layer, and those import this package for __version__."""
    if name in API:
        from . import api
        return getattr(api, name)
    raise AttributeError(f"module 'fila_petsc' has no attribute {name!r}")
