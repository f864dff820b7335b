"""Floquet multipliers of a periodic orbit: eigenvalues of the monodromy matrix D Phi_T(x0).

The monodromy is the PeriodicProblem's operator (central differences in the chart at x0, two time-T
maps per product). SLEPc Krylov-Schur returns the largest |mu| (prefix eps_ as for steady spectra); the
dense path builds every column (spread over MPI ranks) for LAPACK. Exponents are log(mu)/T in 1/tau.
One multiplier is 1 (the flow direction); the isotropic case has a second for orbits that are not
rotating waves (the problem's symmetry_directions)."""
import time

import numpy as np

from ..petsc_env import petsc
from ..solvers.eigen import eigensolve
from ..solvers.newton import make_shell
from .dense import dense_jacobian, sorted_eig


def multipliers(problem, q, T, lam=None, h=1e-4, nev=6, method="slepc", prefix="", comm=None, column_comm=None):
    """Floquet multipliers of the orbit (q, T) at the parameter value lam, sorted by decreasing |mu|,
    their vectors, and timing info. SLEPc stops at the accuracy rule's absolute residual: the products
    carry finite-difference noise of ~ inner_tol / h + h^2."""
    fil = problem.filament(lam)
    ctx, shoot = problem.monodromy_operator(fil, q, T, h)
    t0 = time.perf_counter()
    if method == "slepc":
        M = make_shell(ctx, fil.ndof, comm or petsc().COMM_SELF)
        mu, V, info = eigensolve(M, nev, "magnitude", tol=problem.accuracy.floquet_eigen_tol, prefix=prefix)
        M.destroy()
    else:
        eye = np.eye(fil.ndof)
        mu, V = sorted_eig(dense_jacobian(lambda j: ctx.apply(eye[j]), fil.ndof, column_comm), key="abs")
        info = {}
    info.update(method=method, wall_s=time.perf_counter() - t0, time_maps=shoot.maps)
    return mu, V, info


def exponents(mu, T):
    """log(mu)/T (1/tau), principal branch."""
    return np.log(np.asarray(mu, dtype=complex)) / T


def split_trivial(mu, count):
    """(trivial, non-trivial) multipliers: the `count` nearest 1 are the trivial ones (a symmetry's is 1 to
    round-off; the time shift's of a fixed-step map is 1 + O(dt^2))."""
    mu = np.asarray(mu)
    order = np.argsort(np.abs(mu - 1))
    return mu[np.sort(order[:count])], mu[np.sort(order[count:])]
