"""Periodic orbits by shooting: Newton-Krylov on (x0, T) with a PETSc SNES per Newton step.

Unknowns X = (w, T): Lie-algebra increments w about the base q_b (x0 = q_b (+) w) and the period T in
tau. Residual
    R(X) = [ Phi_T(x0) (-) x0 ,  F_hat(q_b) . w ],
the second row the phase condition (the hyperplane through q_b normal to F(q_b), F = d/dt of the
state). The base is re-centred at every Newton step (q_b <- x0, w <- 0): each step is one SNES
iteration (prefix orbit_, newtonls with bt line search by default, -orbit_snes_type newtontr for the
trust region), the Jacobian a MatPython shell of forward differences of R, solved by GMRES.

Accuracy (one option, `accuracy` A, in rad): the step's Broyden tolerance is A/100, the difference
step sqrt(A/100), the SNES target |R|_inf <= A; each can still be overridden (-ivp_tol through
`inner_tol`, -orbit_snes_*, -orbit_ksp_*).
"""
import numpy as np

from ..integrate.bdf2 import StepFailure, flow_map
from .steady import ForwardDifferenceJacobian, PETSc, SolveFailure, newton_krylov


class Shooting:
    """The time-T map and the shooting residual of one filament, times in tau."""

    def __init__(self, fil, tau, steps, inner_tol):
        self.fil, self.tau, self.steps, self.inner_tol = fil, tau, int(steps), float(inner_tol)
        self.maps = 0
        self.last_failure = None

    def flow(self, q, T):
        self.maps += 1
        return flow_map(self.fil, q, T * self.tau, self.steps, tol=self.inner_tol)

    def residual(self, base, fhat, X, inside_solver=True):
        """R(X); inside a PETSc callback a failed or unphysical trial (T <= 0, through the wall, a step
        that did not converge) returns a huge residual so that the line search backs off, since an
        exception cannot cross PETSc."""
        q = self.fil.perturb(base, X[:-1])
        try:
            if not X[-1] > 0:
                raise ArithmeticError(f"non-positive period T = {X[-1]:.4g}")
            R = self.fil.difference(self.flow(q, X[-1]), q)
        except (ArithmeticError, StepFailure) as err:
            if not inside_solver:
                raise
            self.last_failure = str(err)
            return np.full(len(X), 1e10)
        return np.append(R, fhat @ X[:-1])


def amplitude(fil, q):
    """|q (-) rest arc|_2, the scale of relative residuals (rad)."""
    return float(np.linalg.norm(fil.difference(q, fil.arc())))


def solve_orbit(fil, q0, T0, tau, steps=200, accuracy=1e-10, inner_tol=None, prefix="orbit_", max_it=25,
                monitor=None, comm=None):
    """Periodic orbit near (q0, T0 in tau). Returns (q, T, info); raises SolveFailure with reasons."""
    try:
        return _solve_orbit(fil, q0, T0, tau, steps, accuracy, inner_tol, prefix, max_it, monitor, comm)
    except (StepFailure, ArithmeticError) as err:
        raise SolveFailure(f"orbit: the time-T map failed ({err}); an inner tolerance accuracy/100 below "
                           "round-off cannot be met: raise -accuracy") from None


def shortest_period(shoot, q, T, largest=8):
    """T/m for the largest m <= largest to which q returns as closely as it does after T: a period
    guess from samples too coarse for the recurrence (an IVP stored every 0.05 tau) can be a multiple
    of the period, and Newton would converge to that multiple of the orbit."""
    d = {m: float(np.max(np.abs(shoot.fil.difference(shoot.flow(q, T / m), q)))) for m in range(1, largest + 1)}
    if d[1] > 0.2 * max(d.values()):
        return T                     # not close to a closed orbit: nothing to tell
    return T / max(m for m in d if d[m] <= 1.5 * d[1])


def _solve_orbit(fil, q0, T0, tau, steps, accuracy, inner_tol, prefix, max_it, monitor, comm):
    comm = comm or PETSc.COMM_SELF
    inner_tol = accuracy / 100 if inner_tol is None else inner_tol
    shoot = Shooting(fil, tau, steps, inner_tol)
    q, T = fil.canonical(q0), float(T0)
    T = shortest_period(shoot, q, T)
    history = []
    info = {"converged": False, "iterations": 0, "linear_iterations": 0}
    for it in range(max_it + 1):
        fq = fil.rhs(q)
        fhat = fq / np.linalg.norm(fq)
        X0 = np.append(np.zeros(fil.ndof), T)
        R0 = shoot.residual(q, fhat, X0, inside_solver=False)
        rn = float(np.max(np.abs(R0)))
        history.append(rn)
        if monitor:
            monitor(it, rn, T)
        if rn <= accuracy:
            info.update(converged=True, iterations=it)
            break
        if it == max_it:
            break
        R = lambda X, q=q, fhat=fhat: shoot.residual(q, fhat, X)  # noqa: E731
        Xa, step = newton_krylov(R, X0, prefix, accuracy, 1, ForwardDifferenceJacobian(R, np.sqrt(inner_tol)),
                                 1e-6, comm)
        reason = step["reason"]
        info["linear_iterations"] += step["linear_iterations"]
        info["snes_reason"], info["ksp_reason"] = step["snes_reason"], step["ksp_reason"]
        if reason < 0 and reason != PETSc.SNES.ConvergedReason.DIVERGED_MAX_IT:
            last = f"; last failed trial: {shoot.last_failure}" if shoot.last_failure else ""
            raise SolveFailure(f"orbit Newton step {it + 1} failed: {info['snes_reason']}, KSP "
                               f"{info['ksp_reason']}, |R|_inf = {rn:.3e} rad (asked {accuracy:g}){last}")
        q, T = fil.perturb(q, Xa[:-1]), float(Xa[-1])
        if not T > 0:
            raise SolveFailure(f"orbit Newton step {it + 1} gave a non-positive period T = {T:.4g}")
    info.update(residual=history[-1], history=history, time_maps=shoot.maps,
                relative_residual=float(np.linalg.norm(R0[:-1]) / max(amplitude(fil, q), 1e-300)))
    if not info["converged"]:
        raise SolveFailure(f"orbit: no convergence in {max_it} Newton steps, |R|_inf = {history[-1]:.3e} rad "
                           f"(asked {accuracy:g}); last SNES {info.get('snes_reason')}, KSP {info.get('ksp_reason')}")
    return q, T, info
