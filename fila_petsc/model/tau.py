"""The relaxation time tau of model.md: tau = 1 / |Re lambda_slowest| of the passive upright filament
(f = 0, kappa0 = 0, beta = 1), from the dense Jacobian of the ODE right-hand side (central differences
in the Lie algebra). Cached per (N, dL, a, eta, K_B, mobility) in memory and on disk
($FILA_PETSC_CACHE, else $XDG_CACHE_HOME/fila_petsc, else ~/.cache/fila_petsc), written atomically.
"""
import json
import os
import tempfile

import numpy as np

from .filament import Filament
from .params import FilamentParams

_memory = {}


def rhs_jacobian(fil, q, h=1e-6):
    """Dense Jacobian of the right-hand side at q by central differences of size h (rad)."""
    n = fil.ndof
    J = np.empty((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        J[:, j] = (fil.rhs(fil.perturb(q, e)) - fil.rhs(fil.perturb(q, -e))) / (2 * h)
    return J


def _cache_path():
    root = os.environ.get("FILA_PETSC_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "fila_petsc")
    return os.path.join(root, "tau.json")


def _key(p):
    return f"N={p.N},dL={p.dL!r},a={p.a!r},eta={p.eta!r},KB={p.KB!r},mobility={p.mobility}"


def compute_tau(p):
    passive = FilamentParams(N=p.N, dL=p.dL, a=p.a, eta=p.eta, KB=p.KB, mobility=p.mobility)
    fil = Filament(passive)
    ev = np.linalg.eigvals(rhs_jacobian(fil, fil.upright()))
    return 1.0 / float(np.min(np.abs(ev.real)))


def relaxation_time(p):
    """tau in code units for the parameters' (N, dL, a, eta, K_B, mobility)."""
    key = _key(p)
    if key in _memory:
        return _memory[key]
    path = _cache_path()
    try:
        with open(path) as fh:
            disk = json.load(fh)
    except (OSError, ValueError):
        disk = {}
    if key not in disk:
        disk[key] = compute_tau(p)
        try:
            os.makedirs(os.path.dirname(path), exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), suffix=".tmp")
            with os.fdopen(fd, "w") as fh:
                json.dump(disk, fh, indent=1, sort_keys=True)
            os.replace(tmp, path)
        except OSError:
            pass  # a read-only home only costs a recomputation next time
    _memory[key] = disk[key]
    return disk[key]
