"""Grand mobility, compiled: `grand_mobility` is the public entry point (fila_petsc.grand_mobility), and
`mobility_product` its product with a load vector without forming it (for many particles).

Same conventions as the NumPy reference in mobility_ref.py, which documents them.
"""
import numpy as np

from .. import _core
from .params import MODELS


def checked_positions(positions, a, eta, model, wall=True):
    if model not in MODELS:
        raise ValueError(f"mobility model {model!r} unknown; allowed: {', '.join(MODELS)}")
    if not (a > 0 and eta > 0):
        raise ValueError(f"a = {a} and eta = {eta} must both be > 0")
    x = np.ascontiguousarray(positions, dtype=float).reshape(-1, 3)
    if wall and model == "rpy-wall" and np.any(x[:, 2] <= 0):
        raise ValueError("rpy-wall needs every centre above the wall (z > 0)")
    return x


def grand_mobility(positions, a=1.0, eta=1.0, model="rpy-wall"):
    """6N x 6N grand mobility of spheres of radius a at `positions` (N, 3) above the wall z = 0.

    Particle-interleaved: rows [U1, W1, U2, ...], columns [F1, T1, F2, ...]; [U; W] = M @ [F; T].
    model: "rpy-wall" (RPY + Swan-Brady wall), "rpy" (unbounded RPY) or "local" (self terms only).
    """
    x = checked_positions(positions, a, eta, model)
    out = np.empty((6 * len(x), 6 * len(x)))
    _core.grand_mobility(len(x), x, float(a), float(eta), model, out)
    return out


def mobility_product(positions, loads, a=1.0, eta=1.0, model="rpy-wall", rows=None, wall_check=True, coupled=None):
    """[U1, W1, U2, ...] = M [F1, T1, F2, ...] for the grand mobility of `grand_mobility`, each pair's
    blocks computed on the fly: O(n^2) work, no 6n x 6n matrix. loads: (n, 6) or (6n,); returns (6n,).
    rows (i0, i1): only the part of the self blocks of those rows and of their pairs with every later
    particle; parts over a partition of the rows sum to the product (ranks share its pairs so).
    wall_check=False takes centres below the wall as they are (a solver's trial, as the core's step does).
    coupled: a (G, G) boolean matrix over G equal groups of consecutive particles (an array's filaments):
    the blocks between groups it leaves False are zero, their pairs skipped."""
    x = checked_positions(positions, a, eta, model, wall_check)
    ft = np.ascontiguousarray(loads, dtype=float).reshape(-1)
    if ft.size != 6 * len(x):
        raise ValueError(f"loads of {ft.size} entries for {len(x)} particles: expected 6 per particle")
    out = np.empty(6 * len(x))
    i0, i1 = rows if rows is not None else (0, len(x))
    if coupled is None:
        _core.mobility_product(len(x), x, ft, float(a), float(eta), model, out, int(i0), int(i1))
        return out
    groups = len(coupled)
    if len(x) % groups:
        raise ValueError(f"{len(x)} particles do not split into {groups} equal groups")
    _core.mobility_product(len(x), x, ft, float(a), float(eta), model, out, int(i0), int(i1),
                           np.ascontiguousarray(coupled, dtype=np.uint8), len(x) // groups)
    return out


def pair_rows(n, parts):
    """Row boundaries (parts + 1,) that split the pairs (i, j > i) of n particles, with their self
    blocks, into `parts` shares of nearly equal work (row i has n - i of them)."""
    work = np.cumsum(np.arange(n, 0, -1, dtype=float))
    edges = [0] + [int(np.searchsorted(work, work[-1] * k / parts)) + 1 for k in range(1, parts)] + [n]
    return np.minimum(np.maximum.accumulate(edges), n)
