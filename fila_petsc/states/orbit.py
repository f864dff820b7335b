"""Periodic orbits of a PeriodicProblem by shooting: Newton-Krylov on X = (w, T), one PETSc SNES
iteration per Newton step (prefix orbit_ by default).

The base is re-centred at every Newton step (q_b <- x0, w <- 0), so that the chart and the phase
condition follow the iterate; the Jacobian is a MatPython shell of forward differences of R (the
problem's), solved by GMRES. -orbit_snes_type newtontr gives the trust region. Tolerances: the
problem's accuracy (target |R|_inf <= A rad)."""
import numpy as np

from ..integrate.bdf2 import StepFailure
from ..solvers.newton import SolveFailure, newton_krylov


def amplitude(fil, q):
    """|q (-) rest arc|_2, the scale of relative residuals (rad)."""
    return float(np.linalg.norm(fil.difference(q, fil.arc())))


def shortest_period(shoot, q, T, largest=8):
    """T/m for the largest m <= largest to which q returns as closely as it does after T: a period
    guess from samples too coarse for the recurrence (an IVP stored every 0.05 tau) can be a multiple
    of the period, and Newton would converge to that multiple of the orbit."""
    d = {m: float(np.max(np.abs(shoot.fil.difference(shoot.flow(q, T / m), q)))) for m in range(1, largest + 1)}
    if d[1] > 0.2 * max(d.values()):
        return T                     # not close to a closed orbit: nothing to tell
    return T / max(m for m in d if d[m] <= 1.5 * d[1])


def solve_orbit(problem, q0, T0, lam=None, prefix="orbit_", max_it=25, monitor=None, comm=None):
    """Periodic orbit near (q0, T0 in tau) at the parameter value lam (default: the problem's).
    Returns (q, T, info); raises SolveFailure with reasons."""
    try:
        return _solve_orbit(problem, q0, T0, lam, prefix, max_it, monitor, comm)
    except (StepFailure, ArithmeticError) as err:
        raise SolveFailure(f"orbit: the time-T map failed ({err}); an inner tolerance accuracy/100 below "
                           "round-off cannot be met: raise the accuracy") from None


def _solve_orbit(problem, q0, T0, lam, prefix, max_it, monitor, comm):
    fil = problem.filament(lam)
    tol = problem.accuracy.orbit()
    shoot = problem.shooting(fil)
    q, T = fil.canonical(q0), float(T0)
    T = shortest_period(shoot, q, T)
    history = []
    info = {"converged": False, "iterations": 0, "linear_iterations": 0}
    for it in range(max_it + 1):
        fhat = problem.flow_normal(fil, q)
        X0 = np.append(np.zeros(fil.ndof), T)
        R0 = shoot.residual(q, fhat, X0)
        rn = float(np.max(np.abs(R0)))
        history.append(rn)
        if monitor:
            monitor(it, rn, T)
        if rn <= tol.atol:
            info.update(converged=True, iterations=it)
            break
        if it == max_it:
            break
        R = shoot.solver_residual(q, fhat)
        Xa, step = newton_krylov(R, X0, prefix=prefix, tolerances=tol, max_it=1, jacobian=problem.newton_jacobian(R),
                                 comm=comm)
        info["linear_iterations"] += step["linear_iterations"]
        info["snes_reason"], info["ksp_reason"] = step["snes_reason"], step["ksp_reason"]
        if step["reason"] < 0 and not step["max_it_reached"]:
            last = f"; last failed trial: {R.last_failure}" if R.last_failure else ""
            raise SolveFailure(f"orbit Newton step {it + 1} failed: {info['snes_reason']}, KSP "
                               f"{info['ksp_reason']}, |R|_inf = {rn:.3e} rad (asked {tol.atol:g}){last}")
        q, T = fil.perturb(q, Xa[:-1]), float(Xa[-1])
        if not T > 0:
            raise SolveFailure(f"orbit Newton step {it + 1} gave a non-positive period T = {T:.4g}")
    info.update(residual=history[-1], history=history, time_maps=shoot.maps,
                relative_residual=float(np.linalg.norm(R0[:-1]) / max(amplitude(fil, q), 1e-300)))
    if not info["converged"]:
        raise SolveFailure(f"orbit: no convergence in {max_it} Newton steps, |R|_inf = {history[-1]:.3e} rad "
                           f"(asked {tol.atol:g}); last SNES {info.get('snes_reason')}, KSP {info.get('ksp_reason')}")
    return q, T, info
