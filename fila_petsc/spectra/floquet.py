"""Floquet multipliers of a periodic orbit: eigenvalues of the monodromy matrix D Phi_T(x0).

The monodromy is applied matrix-free in the chart at x0: M v = [Phi_T(x0 (+) h u) (-) Phi_T(x0 (-) h u)]
|v| / 2h, u = v/|v| (central differences; two time-T maps per product). SLEPc Krylov-Schur returns the
largest |mu| (prefix eps_ as for steady spectra); the dense path builds every column (spread over MPI
ranks) for LAPACK. Exponents are log(mu)/T in 1/tau. One multiplier is 1 (the flow direction); the
isotropic case has a second for orbits that are not rotating waves (model.md).
"""
import time

import numpy as np

from ..states.orbit import Shooting
from ..states.steady import CentralDifferenceJacobian, make_shell
from .dense import dense_jacobian, sorted_eig


def monodromy_operator(fil, q, T, tau, steps, inner_tol, h):
    shoot = Shooting(fil, tau, steps, inner_tol)
    ctx = CentralDifferenceJacobian(lambda w: fil.difference(shoot.flow(fil.perturb(q, w), T), q), h)
    ctx.set_base(np.zeros(fil.ndof))
    return ctx, shoot


def multipliers(fil, q, T, tau, steps=200, inner_tol=1e-12, h=1e-4, nev=6, method="slepc", tol=1e-10, comm=None,
                column_comm=None):
    """Floquet multipliers sorted by decreasing |mu|, their vectors, and timing info. SLEPc stops at an
    absolute residual `tol`: the products carry finite-difference noise of ~ inner_tol / h + h^2."""
    ctx, shoot = monodromy_operator(fil, q, T, tau, steps, inner_tol, h)
    t0 = time.perf_counter()
    if method == "slepc":
        from .eps import PETSc, eigensolve
        M = make_shell(ctx, fil.ndof, comm or PETSc.COMM_SELF)
        mu, V, info = eigensolve(M, nev, "magnitude", tol=tol)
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


def symmetry_directions(fil, q):
    """The state directions of the unit multipliers that symmetry gives an orbit through q: the time
    shift (the flow F(q)), and in the isotropic 3D case the rotation about z (frames turned back about
    t), unless the orbit is a rotating wave, whose time shift is that rotation. Unit vectors."""
    flow = fil.rhs(q)
    out = [flow / np.linalg.norm(flow)]
    p = fil.p
    if p.planar or p.kappa0 != 0 or p.beta != 1:
        return out
    from ..model import filament_ref
    t = filament_ref.frames(q)[0][1:]
    generator = (np.array([0.0, 0.0, 1.0]) - t).ravel()
    generator /= np.linalg.norm(generator)
    if abs(generator @ out[0]) <= 0.999:
        out.append(generator)
    return out


def trivial_count(fil, q):
    """Unit multipliers by symmetry (see symmetry_directions)."""
    return len(symmetry_directions(fil, q))


def split_trivial(mu, count):
    """(trivial, non-trivial) multipliers: the `count` nearest 1 are the trivial ones (a symmetry's is 1 to
    round-off; the time shift's of a fixed-step map is 1 + O(dt^2))."""
    mu = np.asarray(mu)
    order = np.argsort(np.abs(mu - 1))
    return mu[np.sort(order[:count])], mu[np.sort(order[count:])]
