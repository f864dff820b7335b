"""Dense Newton for steady states of small filaments: F(q) = 0 with the FD Jacobian and LAPACK.

The cross-check path (and the starting state `-ivp_init steady`); the PETSc SNES solver is the
production path. Steps are damped by backtracking on |F| so that the solve starts from far away.
"""
import numpy as np

from ..model.tau import rhs_jacobian


class SteadyFailure(RuntimeError):
    pass


def steady_state(fil, q0, atol, maxit=50):
    """Newton until |F|_inf <= atol (rad per code time). Returns (q, |F|_inf, iterations);
    raises SteadyFailure with the reason."""
    q = fil.canonical(q0)
    r = fil.rhs(q)
    for it in range(maxit):
        rn = np.max(np.abs(r))
        if rn <= atol:
            return q, rn, it
        step = -np.linalg.solve(rhs_jacobian(fil, q), r)
        lam = 1.0
        while lam > 1e-4:
            try:
                qt = fil.perturb(q, lam * step)
                rt = fil.rhs(qt)
            except ArithmeticError:
                rt = None
            if rt is not None and np.max(np.abs(rt)) < (1 - 1e-4 * lam) * rn:
                break
            lam /= 2
        else:
            raise SteadyFailure(f"dense Newton stalled at iteration {it}: |F| = {rn:.3e} (line search failed)")
        q, r = qt, rt
    raise SteadyFailure(f"dense Newton: no convergence in {maxit} iterations, |F| = {np.max(np.abs(r)):.3e}")
