"""Steady states as zeros of the ODE right-hand side, by a matrix-free PETSc SNES.

Unknowns: the Lie-algebra increments w (ndof) about a base state q_b, state q = q_b (+) w. The residual is
F(w) = tau * Omega(q) (rad per tau), so tolerances read in the units in which eigenvalues are reported.
The Jacobian is a MatPython shell applying central differences of F (see `CentralDifferenceJacobian`);
KSP GMRES solves the Newton updates, unpreconditioned by default (any -steady_pc_type works on a
shell that can mult only: none, or a user's choice). Globalisation: -steady_snes_type newtonls (line
search, default bt) or newtontr (trust region). Every knob is in the options database under `prefix`.
"""
import numpy as np

from ..petsc_env import import_petsc

PETSc = import_petsc()


class SolveFailure(RuntimeError):
    """A nonlinear solve that did not converge; the message carries SNES and KSP reasons."""


SNES_REASONS = {v: k for k, v in vars(PETSc.SNES.ConvergedReason).items() if isinstance(v, int)}
KSP_REASONS = {v: k for k, v in vars(PETSc.KSP.ConvergedReason).items() if isinstance(v, int)}


def fd_step(accuracy):
    """Finite-difference step (rad) for central differences of a function accurate to `accuracy`
    (relative): h = accuracy^(1/3) balances truncation h^2 against round-off accuracy / h."""
    return float(np.cbrt(max(accuracy, 1e-16)))


class CentralDifferenceJacobian:
    """MatPython context: J v by central differences of F along v/|v| with step h, at the base point x.

    order 2: (F(x+hu) - F(x-hu)) / 2h; order 4: (8 [F(x+hu) - F(x-hu)] - [F(x+2hu) - F(x-2hu)]) / 12h,
    whose O(h^4) truncation lets h be large enough that round-off stays near 1e-12 (spectra)."""

    def __init__(self, function, h, order=2):
        if order not in (2, 4):
            raise ValueError("finite-difference order must be 2 or 4")
        self.function = function
        self.h = h
        self.order = order
        self.x = None

    def set_base(self, x):
        self.x = np.array(x)

    def apply(self, v):
        nv = np.linalg.norm(v)
        if nv == 0:
            return np.zeros_like(v)
        d = (self.h / nv) * v
        first = self.function(self.x + d) - self.function(self.x - d)
        if self.order == 2:
            return first * (nv / (2 * self.h))
        second = self.function(self.x + 2 * d) - self.function(self.x - 2 * d)
        return (8 * first - second) * (nv / (12 * self.h))

    def mult(self, mat, x, y):
        y.array = self.apply(x.array_r)


class ForwardDifferenceJacobian(CentralDifferenceJacobian):
    """J v = |v| (F(x + h v/|v|) - F(x)) / h, F(x) kept from the Newton point: one evaluation per product
    (for residuals that cost a time-T map)."""

    def set_base(self, x):
        super().set_base(x)
        self.f0 = self.function(self.x)

    def apply(self, v):
        nv = np.linalg.norm(v)
        if nv == 0:
            return np.zeros_like(v)
        return (self.function(self.x + (self.h / nv) * v) - self.f0) * (nv / self.h)


def make_shell(ctx, n, comm):
    J = PETSc.Mat().createPython([n, n], context=ctx, comm=comm)
    J.setUp()
    return J


def newton_krylov(residual, x0, prefix, atol, max_it, jacobian, ksp_rtol, comm=None, monitor=None):
    """Matrix-free Newton-Krylov by a PETSc SNES (newtonls unless the options say otherwise) with the
    difference Jacobian `jacobian` and unpreconditioned GMRES; every knob under `prefix`.
    Returns (x, info) with the SNES and KSP reasons; the caller judges convergence."""
    comm = comm or PETSc.COMM_SELF
    n = len(x0)
    J = make_shell(jacobian, n, comm)
    X = PETSc.Vec().createSeq(n, comm=comm)
    R = X.duplicate()
    X.array = x0

    def form_function(snes, x, f):
        f.array = residual(x.array_r)

    def form_jacobian(snes, x, Jm, Pm):
        jacobian.set_base(x.array_r)

    snes = PETSc.SNES().create(comm=comm)
    snes.setOptionsPrefix(prefix)
    snes.setType("newtonls")
    snes.setFunction(form_function, R)
    snes.setJacobian(form_jacobian, J, J)
    snes.setTolerances(atol=atol, rtol=1e-30, stol=1e-30, max_it=max_it)
    ksp = snes.getKSP()
    ksp.setType("gmres")
    ksp.setGMRESRestart(min(n, 200))
    ksp.getPC().setType("none")
    ksp.setTolerances(rtol=ksp_rtol, max_it=10 * n)
    if monitor:
        snes.setMonitor(lambda s, it, fn: monitor(it, fn))
    snes.setFromOptions()
    snes.solve(None, X)
    reason = snes.getConvergedReason()
    info = {"reason": reason, "converged": bool(reason > 0),
            "snes_reason": SNES_REASONS.get(reason, str(reason)),
            "ksp_reason": KSP_REASONS.get(ksp.getConvergedReason(), str(ksp.getConvergedReason())),
            "iterations": snes.getIterationNumber(), "linear_iterations": snes.getLinearSolveIterations(),
            "snes_type": snes.getType()}
    x = X.array.copy()
    for obj in (snes, J, X, R):
        obj.destroy()
    return x, info


def snes_solve(residual, x0, prefix, accuracy, comm=None, max_it=50, monitor=None):
    """Solve residual(x) = 0 from x0 to |F|_2 <= accuracy. Returns (x, info)."""
    calls = {"F": 0}

    def counted(x):
        calls["F"] += 1
        return residual(x)

    jac = CentralDifferenceJacobian(counted, fd_step(accuracy * 1e-6))
    x, info = newton_krylov(counted, x0, prefix, accuracy, max_it, jac, 1e-6, comm, monitor)
    info["function_evaluations"] = calls["F"]
    info["residual"] = float(np.max(np.abs(residual(x))))
    return x, info


def solve_steady(fil, q0, tau, prefix="steady_", accuracy=1e-10, comm=None, monitor=None):
    """Steady state near q0. Returns (q, info); info['residual'] is |tau Omega|_inf (rad/tau).

    Raises SolveFailure (with SNES/KSP reasons and the last residual) unless SNES converged."""
    base = fil.canonical(q0)

    def residual(w):
        try:
            return tau * fil.rhs(fil.perturb(base, w))
        except ArithmeticError:
            # an unphysical trial state (through the wall): a huge residual makes the line search
            # backtrack (petsc4py 3.18 has no SNESSetFunctionDomainError; exceptions cannot cross PETSc)
            return np.full(len(w), 1e10)

    w, info = snes_solve(residual, np.zeros(fil.ndof), prefix, accuracy, comm, monitor=monitor)
    if not info["converged"]:
        raise SolveFailure(f"steady SNES ({info['snes_type']}) did not converge: {info['snes_reason']} "
                           f"after {info['iterations']} iterations, last KSP {info['ksp_reason']}, "
                           f"|F|_inf = {info['residual']:.3e} rad/tau (asked {accuracy:g})")
    return fil.perturb(base, w), info


def steady_from_rest(fil, tau, prefix="steady_", accuracy=1e-10, df=2.5, comm=None, monitor=None):
    """The steady state on the branch through the rest arc: natural continuation in f from f = 0
    (where the arc is exact) in steps of at most df, each step started from the last state."""
    from ..model.filament import Filament
    p = fil.p
    q = fil.arc()
    if p.f == 0 or p.kappa0 == 0:          # the rest arc (upright for kappa0 = 0) is steady at any f
        return solve_steady(fil, q, tau, prefix, accuracy, comm, monitor)
    steps = int(np.ceil(abs(p.f) / df))
    for k in range(1, steps + 1):
        stage = fil if k == steps else Filament(p.with_(f=p.f * k / steps))
        q, info = solve_steady(stage, q, tau, prefix, accuracy, comm, monitor if k == steps else None)
    info["continuation_steps"] = steps
    return q, info
