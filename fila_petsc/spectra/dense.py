"""Dense spectra for small states: every column of the Jacobian by central differences, then LAPACK.

The cross-check of the SLEPc path and the source of full spectra. Columns can be spread over MPI
ranks (`comm`): rank r computes columns r, r + P, ..., and they are gathered on every rank.
"""
import numpy as np


def dense_jacobian(apply_column, n, comm=None):
    """Matrix with columns apply_column(j) (j = 0..n-1), computed round-robin over comm's ranks."""
    rank, size = (comm.Get_rank(), comm.Get_size()) if comm is not None else (0, 1)
    cols = {j: apply_column(j) for j in range(rank, n, size)}
    if size > 1:
        merged = {}
        for part in comm.allgather(cols):
            merged.update(part)
        cols = merged
    return np.stack([cols[j] for j in range(n)], axis=1)


def sorted_eig(A, key="real"):
    """Eigenvalues and right eigenvectors, sorted by decreasing real part ('real') or modulus ('abs')."""
    w, V = np.linalg.eig(A)
    order = np.lexsort((-w.imag, -(w.real if key == "real" else np.abs(w))))
    return w[order], V[:, order]


def in_plane_fraction(fil, v):
    """Share of |v|^2 in rotations about y (in-plane modes of a state in the (x, z) plane)."""
    if fil.p.planar:
        return 1.0
    w = np.abs(np.asarray(v).reshape(-1, 3)) ** 2
    return float(w[:, 1].sum() / w.sum())
