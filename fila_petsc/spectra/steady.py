"""Rightmost eigenvalues of the Jacobian at a steady state: SLEPc Krylov-Schur on the problem's shell
Jacobian, the dense path (every column, LAPACK), or both."""
import time

import numpy as np

from ..petsc_env import petsc
from ..solvers.eigen import eigensolve
from ..solvers.newton import SolveFailure, make_shell
from .dense import dense_jacobian, in_plane_fraction, sorted_eig

METHODS = ("slepc", "dense", "both")
TRANSFORMS = ("plain", "sinvert")


class EigenFailure(SolveFailure):
    """SLEPc converged fewer eigenpairs than asked."""


def rightmost(problem, fil, q, nev, h=2e-4, transform="plain", target=10.0, prefix=""):
    """The nev rightmost eigenvalues (1/tau) and vectors by SLEPc, and the solver's info."""
    ctx = problem.jacobian_operator(fil, q, h)
    J = make_shell(ctx, fil.ndof, petsc().COMM_SELF)
    w, V, info = eigensolve(J, nev, "real", tol=problem.accuracy.steady_eigen_tol, prefix=prefix,
                            transform=transform, target=target)
    J.destroy()
    return w, V, info


def dense_spectrum(problem, fil, q, h=2e-4, column_comm=None):
    """Every eigenvalue (1/tau) and vector, sorted by decreasing real part."""
    ctx = problem.jacobian_operator(fil, q, h)
    eye = np.eye(fil.ndof)
    return sorted_eig(dense_jacobian(lambda j: ctx.apply(eye[j]), fil.ndof, column_comm))


def steady_spectrum(problem, fil, q, nev, method="slepc", h=2e-4, transform="plain", target=10.0, column_comm=None):
    """The spectrum record of a steady state: eigenvalues, eigenvectors, their in-plane fractions (an
    array's: its filaments' together, each in its own frame), an array's mirror parities where it has a
    mirror (model/array.py mirror_parity), and per method the solver's info or the dense eigenvalues and
    wall time."""
    out = {}
    if method in ("slepc", "both"):
        w, V, info = rightmost(problem, fil, q, nev, h, transform, target)
        if len(w) < min(nev, fil.ndof - 2):
            raise EigenFailure(f"SLEPc converged {len(w)} of {nev} eigenpairs in {info['iterations']} iterations")
        out.update(eigenvalues=w[:nev], eigenvectors=V[:, :nev], eps=info)
    if method in ("dense", "both"):
        t0 = time.perf_counter()
        wd, Vd = dense_spectrum(problem, fil, q, h, column_comm)
        out["dense_eigenvalues"] = wd
        out["dense_wall_s"] = time.perf_counter() - t0
        if "eigenvalues" not in out:
            out.update(eigenvalues=wd[:nev], eigenvectors=Vd[:, :nev])
    out["in_plane_fraction"] = [in_plane_fraction(fil, out["eigenvectors"][:, k])
                                for k in range(out["eigenvectors"].shape[1])]
    parity = fil.mirror_parity(q, out["eigenvectors"]) if hasattr(fil, "mirror_parity") else None
    if parity is not None:
        out["mirror_parity"] = parity
    return out
