"""One step of the geometric BDF schemes of model.md in plain NumPy: the readable reference.

Unknowns z = (lambda, u): the constraint multipliers (tether, clamp, links) and the Lie-algebra
increments u_i of segments 2..N, q_i^{n+1} = qexp(u_i) (x) q_i^n. Residual, per segment and in the
model's components (model/geometry.py gives the layouts):
  translation   Y_i - Htr_i - b dt V_i                          (Y from the robot arm)
  clamp         b dt W_1
  rotation      u_i - Hrot_i - b dt dexp^{-1}_{u_i}(W_i),        i >= 2
with the formula's history Htr = sum_j a_j Y^{n+1-j} and Hrot = sum_{j>=1} a_{j+1} (q^{n-j} (-) q^n) (for
BDF2, (a_1, a_2, b) = (4/3, -1/3, 2/3), so Hrot = u^n/3; backward Euler: Htr = Y^n, Hrot = 0, b = 1).
Broyden's ("good") method solves it from an approximate Jacobian: the forward-difference Jacobian of
the same residual with self-mobility only. The compiled core (fila_petsc/_core.c) has the same residual
and iteration and is tested against this step; its approximate Jacobian differs (see _core.c).
"""
import numpy as np

from ..model import filament_ref as fr
from ..model.geometry import Y_HAT, constraint_layout
from ..model.quaternion import dexpinv, qexp, qmul


class BroydenFailure(RuntimeError):
    pass


def _rotation_vectors(p, u):
    return np.outer(u, Y_HAT) if p.planar else u.reshape(-1, 3)


def residual(p, z, qn, Htr, Hrot, dt, b, mobility=None, extra_force=None):
    """BDF residual (N * ncomp,) at unknowns z; `mobility` overrides the model's level (for J0)."""
    pm = p if mobility is None else p.with_(mobility=mobility)
    nl = len(constraint_layout(p.N, p.planar))
    lam, u = z[:nl], z[nl:]
    w = _rotation_vectors(p, u)
    q = qn.copy()
    q[1:] = qmul(qexp(w), qn[1:])
    Y = fr.positions(p, q)
    M, Gt = fr.reduced_operators(pm, q)
    F, T = fr.external_loads(p, q, extra_force)
    U = (M @ (fr.compact(p, np.hstack([F, T])).ravel() + Gt @ lam)).reshape(p.N, -1)
    tdims = [0, 2] if p.planar else [0, 1, 2]
    nt = len(tdims)
    R = np.empty_like(U)
    R[:, :nt] = Y[:, tdims] - Htr[:, tdims] - b * dt * U[:, :nt]
    R[0, nt:] = b * dt * U[0, nt:]
    if p.planar:
        R[1:, nt:] = (u - Hrot - b * dt * U[1:, 2])[:, None]
    else:
        R[1:, nt:] = (w - Hrot.reshape(-1, 3) - b * dt * dexpinv(w, U[1:, 3:6]))
    return R.ravel()


def approximate_jacobian(fun, z0, h=1e-7):
    r0 = fun(z0)
    J = np.empty((len(r0), len(z0)))
    for j in range(len(z0)):
        zj = z0.copy()
        dz = h * (1.0 + abs(z0[j]))
        zj[j] += dz
        J[:, j] = (fun(zj) - r0) / dz
    return J


def broyden(fun, z0, J0, tol, maxit):
    """Good Broyden with full steps (Kelley's recursion on the inverse update). Returns z, iters, |R|."""
    z = z0.copy()
    r = fun(z)
    steps = []
    s = -np.linalg.solve(J0, r)
    for it in range(1, maxit + 1):
        z = z + s
        steps.append(s)
        r = fun(z)
        rn = np.max(np.abs(r))
        if rn <= tol:
            return z, it, rn
        v = -np.linalg.solve(J0, r)
        for k in range(len(steps) - 1):
            v = v + steps[k + 1] * (steps[k] @ v) / (steps[k] @ steps[k])
        sl = steps[-1]
        s = v / (1.0 - (sl @ v) / (sl @ sl))
    raise BroydenFailure(f"Broyden did not reach |R| <= {tol:g} in {maxit} iterations (|R| = {rn:.3e})")


def step(p, qn, Htr, Hrot, lam_guess, u_guess, dt, b, tol=1e-11, maxit=60, extra_force=None):
    """One step; returns (q^{n+1}, u^{n+1}, Y^{n+1}, lambda^{n+1}, iterations)."""
    args = (qn, Htr, Hrot, dt, b)
    fun = lambda z: residual(p, z, *args, extra_force=extra_force)  # noqa: E731
    z0 = np.concatenate([lam_guess, u_guess])
    J0 = approximate_jacobian(lambda z: residual(p, z, *args, mobility="local", extra_force=extra_force), z0)
    z, iters, _ = broyden(fun, z0, J0, tol, maxit)
    nl = len(lam_guess)
    u = z[nl:]
    q = qn.copy()
    q[1:] = qmul(qexp(_rotation_vectors(p, u)), qn[1:])
    return q, u, fr.positions(p, q), z[:nl], iters
