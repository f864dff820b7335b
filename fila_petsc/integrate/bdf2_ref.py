"""One step of the geometric BDF2 scheme of model.md in plain NumPy: the readable reference.

Unknowns z = (lambda, u): the constraint multipliers (tether, clamp, links) and the Lie-algebra
increments u_i of segments 2..N, q_i^{n+1} = qexp(u_i) (x) q_i^n. Residual, per segment and in the
model's components (model/geometry.py gives the layouts):
  translation   Y_i - a1 Y_i^n - a2 Y_i^{n-1} - b dt V_i        (Y from the robot arm)
  clamp         b dt W_1
  rotation      u_i - g u_i^n - b dt dexp^{-1}_{u_i}(W_i),        i >= 2
with (a1, a2, b, g) = (4/3, -1/3, 2/3, 1/3) for BDF2 and (1, 0, 1, 0) for the backward-Euler start.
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


def residual(p, z, qn, un, Yn, Ynm1, dt, coeffs, mobility=None, extra_force=None):
    """BDF residual (N * ncomp,) at unknowns z; `mobility` overrides the model's level (for J0)."""
    a1, a2, b, g = coeffs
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
    R[:, :nt] = Y[:, tdims] - a1 * Yn[:, tdims] - a2 * Ynm1[:, tdims] - b * dt * U[:, :nt]
    R[0, nt:] = b * dt * U[0, nt:]
    if p.planar:
        R[1:, nt:] = (u - g * un - b * dt * U[1:, 2])[:, None]
    else:
        R[1:, nt:] = (w - g * un.reshape(-1, 3) - b * dt * dexpinv(w, U[1:, 3:6]))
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


def step(p, qn, un, Yn, Ynm1, lam_guess, u_guess, dt, coeffs, tol=1e-11, maxit=60, extra_force=None):
    """One step; returns (q^{n+1}, u^{n+1}, Y^{n+1}, lambda^{n+1}, iterations)."""
    args = (qn, un, Yn, Ynm1, dt, coeffs)
    fun = lambda z: residual(p, z, *args, extra_force=extra_force)  # noqa: E731
    z0 = np.concatenate([lam_guess, u_guess])
    J0 = approximate_jacobian(lambda z: residual(p, z, *args, mobility="local", extra_force=extra_force), z0)
    z, iters, _ = broyden(fun, z0, J0, tol, maxit)
    nl = len(lam_guess)
    u = z[nl:]
    q = qn.copy()
    q[1:] = qmul(qexp(_rotation_vectors(p, u)), qn[1:])
    return q, u, fr.positions(p, q), z[:nl], iters
