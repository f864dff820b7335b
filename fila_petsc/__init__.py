"""fila_petsc: steady states, periodic orbits and continuation of active elastic filaments.

Layers (each a subpackage): model (the filament: parameters, mobility, right-hand side),
integrate (the geometric BDF2 time stepper and the time-T map), io (HDF5 results), cli (the `fila`
command).
"""
__version__ = "0.1.0"

from .model.mobility import grand_mobility  # noqa: E402,F401
__all__ = ["grand_mobility", "__version__"]
