"""Steady states of a SteadyProblem by matrix-free Newton-Krylov (PETSc SNES, prefix steady_ by default).

The Jacobian is a MatPython shell of central differences of the residual (the problem's chart about
the start state); KSP GMRES solves the Newton updates, unpreconditioned by default (any -steady_pc_type
works on a shell that can mult only: none, or a user's choice). Globalisation: -steady_snes_type
newtonls (line search, default bt) or newtontr (trust region). Tolerances: the problem's accuracy."""
import numpy as np

from ..problems.point import Point
from ..problems.steady import SteadyProblem
from ..solvers.newton import SolveFailure, counted, newton_krylov


def solve_steady(problem, q0, lam=None, prefix="steady_", comm=None, monitor=None, max_it=50):
    """Steady state near q0 at the parameter value lam (default: the problem's). Returns (q, info);
    info['residual'] is |tau Omega|_inf (rad/tau). Raises SolveFailure (with SNES/KSP reasons and the
    last residual) unless SNES converged."""
    fil = problem.filament(lam)
    base = Point(fil.canonical(q0), None, problem.lam() if lam is None else float(lam))
    tol = problem.accuracy.steady()
    guard = problem.solver_residual(fil, base)
    residual = counted(guard)
    w, info = newton_krylov(residual, np.zeros(fil.ndof), prefix=prefix, tolerances=tol, max_it=max_it,
                            jacobian=problem.newton_jacobian(fil, base, residual), comm=comm, monitor=monitor)
    info["function_evaluations"] = residual.calls
    final = problem.solver_residual(fil, base)
    info["residual"] = float(np.max(np.abs(final(w))))
    # the target is |F|_inf; SNES tests |F|_2, which can stall at the noise floor just above it (a line
    # search that fails there, at N = 40, with |F|_inf = 5e-11 against 1e-10)
    info["converged"] = info["converged"] or info["residual"] <= tol.atol
    if not info["converged"]:
        why = final.last_failure or guard.last_failure
        raise SolveFailure(f"steady SNES ({info['snes_type']}) did not converge: {info['snes_reason']} "
                           f"after {info['iterations']} iterations, last KSP {info['ksp_reason']}, "
                           f"|F|_inf = {info['residual']:.3e} rad/tau (asked {tol.atol:g})"
                           + (f"; a failed evaluation: {why}" if why else ""))
    return fil.perturb(base.q, w), info


def steady_from_rest(problem, lam=None, df=2.5, prefix="steady_", comm=None, monitor=None):
    """The steady state on the branch through the rest arc: natural continuation in f from f = 0
    (where the arc is exact) in steps of at most df, each step started from the last state."""
    fil = problem.filament(lam)
    p = fil.p
    q = fil.arc()
    if p.f == 0 or p.kappa0 == 0:          # the rest arc (upright for kappa0 = 0) is steady at any f
        return solve_steady(problem, q, lam, prefix, comm, monitor)
    stages = SteadyProblem(p, "f", problem.accuracy, problem.layout)
    steps = int(np.ceil(abs(p.f) / df))
    for k in range(1, steps + 1):
        q, info = solve_steady(stages, q, p.f if k == steps else p.f * k / steps, prefix, comm, monitor if k == steps else None)
    info["continuation_steps"] = steps
    return q, info
