"""Matrix-free Newton-Krylov by a PETSc SNES with a MatPython shell Jacobian and unpreconditioned GMRES.

Every object is created under a required options prefix and configured by setFromOptions, so that any
knob (-PREFIX_snes_type newtontr, -PREFIX_ksp_rtol, ...) can be changed without code."""
import numpy as np

from ..petsc_env import petsc


class SolveFailure(RuntimeError):
    """A nonlinear solve that did not converge; the message carries SNES and KSP reasons."""


def reason_name(enum, value):
    names = {v: k for k, v in vars(enum).items() if isinstance(v, int)}
    return names.get(value, str(value))


def make_shell(ctx, n, comm):
    """An n x n MatPython shell applying ctx.mult."""
    J = petsc().Mat().createPython([n, n], context=ctx, comm=comm)
    J.setUp()
    return J


class ShellPreconditioner:
    """PCPython context applying y = P^-1 x by a function of arrays."""

    def __init__(self, apply):
        self.function = apply

    def apply(self, pc, x, y):
        y.array = self.function(x.array_r)


def newton_krylov(residual, x0, *, prefix, tolerances, max_it, jacobian, comm=None, monitor=None,
                  preconditioner=None):
    """Solve residual(x) = 0 from x0 by SNES (newtonls unless the options say otherwise) with the
    difference Jacobian context `jacobian` (set_base at each Newton point); stop at |F|_2 <= atol.
    `preconditioner`: a function y = P^-1 x applied on the right (GMRES's residual stays the true one),
    else none. Returns (x, info) with the SNES and KSP reasons; the caller judges convergence."""
    if not prefix:
        raise ValueError("a solver needs its own options prefix")
    PETSc = petsc()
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
    snes.setTolerances(atol=tolerances.atol, rtol=1e-30, stol=1e-30, max_it=max_it)
    ksp = snes.getKSP()
    ksp.setType("gmres")
    ksp.setGMRESRestart(min(n, 200))
    if preconditioner is None:
        ksp.getPC().setType("none")
    else:
        ksp.getPC().setType("python")
        ksp.getPC().setPythonContext(ShellPreconditioner(preconditioner))
        ksp.setPCSide(PETSc.PC.Side.RIGHT)
    ksp.setTolerances(rtol=tolerances.ksp_rtol, atol=tolerances.ksp_atol, max_it=10 * n)
    if monitor:
        snes.setMonitor(lambda s, it, fn: monitor(it, fn))
    snes.setFromOptions()
    try:
        snes.solve(None, X)
    except PETSc.Error as err:
        # an exception raised in a callback: petsc4py 3.18 re-raises it, 3.26 raises PETSc error 101 with it
        # as the cause; the callers catch what their residual raises (ParameterError, ...)
        if isinstance(err.__cause__, Exception):
            raise err.__cause__ from None
        raise
    reason = snes.getConvergedReason()
    info = {"reason": reason, "converged": bool(reason > 0),
            "snes_reason": reason_name(PETSc.SNES.ConvergedReason, reason),
            "ksp_reason": reason_name(PETSc.KSP.ConvergedReason, ksp.getConvergedReason()),
            "max_it_reached": reason == PETSc.SNES.ConvergedReason.DIVERGED_MAX_IT,
            "iterations": snes.getIterationNumber(), "linear_iterations": snes.getLinearSolveIterations(),
            "snes_type": snes.getType()}
    x = X.array.copy()
    for obj in (snes, J, X, R):
        obj.destroy()
    return x, info


def counted(function):
    """function with a call counter (.calls)."""
    def wrapper(x):
        wrapper.calls += 1
        return function(x)
    wrapper.calls = 0
    return wrapper


def guarded(function, n, failures=(ArithmeticError,)):
    """function, or a huge residual where it raises one of `failures`: inside a PETSc callback an
    unphysical trial (a state through the wall, a step that did not converge) must make the line search
    back off, since an exception cannot cross PETSc (and petsc4py 3.18 has no SNESSetFunctionDomainError)."""
    def wrapper(x):
        try:
            return function(x)
        except failures as err:
            wrapper.last_failure = str(err)
            return np.full(n, 1e10)
    wrapper.last_failure = None
    return wrapper
