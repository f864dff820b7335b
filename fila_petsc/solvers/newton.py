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


class NewtonKrylov:
    """One SNES (newtonls unless the options say otherwise) on residual(x) = 0 with a MatPython shell
    Jacobian (the context `jacobian`, set_base at each Newton point) and GMRES, built once under `prefix`
    and solved from any number of starts (solve); destroy() or a with block frees it.

    `preconditioner`: a function y = P^-1 x applied on the right (GMRES's residual stays the true one),
    else none. `converged(it, x, f)`: the stopping test, True when x (Newton step `it`, residual f) is
    converged, in place of SNES's |F|_2 <= atol (max_it then ends the solve as DIVERGED_MAX_IT).
    `rebase(x)`: called at the start of every Newton step after the first, returns (x, f), the same
    iterate's coordinates in a chart re-centred about it and its residual there, or None to keep x."""

    def __init__(self, residual, n, *, prefix, tolerances, max_it, jacobian, comm=None, monitor=None,
                 preconditioner=None, converged=None, rebase=None):
        if not prefix:
            raise ValueError("a solver needs its own options prefix")
        PETSc = petsc()
        comm = comm or PETSc.COMM_SELF
        self.residual, self.jacobian, self.max_it = residual, jacobian, max_it
        self.J = make_shell(jacobian, n, comm)
        self.X, self.R = PETSc.Vec().createSeq(n, comm=comm), PETSc.Vec().createSeq(n, comm=comm)
        for obj in (self.J, self.X, self.R):
            obj.setOptionsPrefix(prefix)
            obj.setFromOptions()
        snes = self.snes = PETSc.SNES().create(comm=comm)
        snes.setOptionsPrefix(prefix)
        snes.setType("newtonls")
        snes.setFunction(self._function, self.R)
        snes.setJacobian(self._jacobian, self.J, self.J)
        snes.setTolerances(atol=tolerances.atol, rtol=1e-30, stol=1e-30, max_it=max_it)
        if converged is not None:
            self.converged = converged
            snes.setConvergenceTest(self._converged)
        if rebase is not None:
            self.rebase = rebase
            snes.setUpdate(self._update)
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

    def _function(self, snes, x, f):
        f.array = self.residual(x.array_r)

    def _jacobian(self, snes, x, Jm, Pm):
        self.jacobian.set_base(x.array_r)

    def _converged(self, snes, it, norms):
        Reason = petsc().SNES.ConvergedReason
        if self.converged(it, snes.getSolution().array_r, snes.getFunction()[0].array_r):
            return Reason.CONVERGED_FNORM_ABS
        return Reason.DIVERGED_MAX_IT if it >= self.max_it else Reason.ITERATING

    def _update(self, snes, it):
        # SNESSetUpdate runs before the step's Jacobian, which is formed at the solution vector and solved
        # for the function vector written here; PETSc 3.18's newtonls and newtontr keep the |F|_2 taken
        # before the hook (later versions take it afresh), so a rebase must leave that norm unchanged to
        # the accuracy wanted of the line search or trust-region ratio
        rebased = self.rebase(snes.getSolution().array_r) if it > 0 else None
        if rebased is not None:
            snes.getSolution().array, snes.getFunction()[0].array = rebased

    def solve(self, x0):
        """Solve from x0. Returns (x, info) with the SNES and KSP reasons; the caller judges convergence."""
        PETSc = petsc()
        self.X.array = x0
        try:
            self.snes.solve(None, self.X)
        except PETSc.Error as err:
            # an exception raised in a callback: petsc4py 3.18 re-raises it, 3.26 raises PETSc error 101 with
            # it as the cause; the callers catch what their residual raises (ParameterError, ...)
            if isinstance(err.__cause__, Exception):
                raise err.__cause__ from None
            raise
        snes = self.snes
        reason = snes.getConvergedReason()
        info = {"reason": reason, "converged": bool(reason > 0),
                "snes_reason": reason_name(PETSc.SNES.ConvergedReason, reason),
                "ksp_reason": reason_name(PETSc.KSP.ConvergedReason, snes.getKSP().getConvergedReason()),
                "max_it_reached": reason == PETSc.SNES.ConvergedReason.DIVERGED_MAX_IT,
                "iterations": snes.getIterationNumber(), "linear_iterations": snes.getLinearSolveIterations(),
                "snes_type": snes.getType()}
        return self.X.array.copy(), info

    def destroy(self):
        for obj in (self.snes, self.J, self.X, self.R):
            obj.destroy()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.destroy()


def newton_krylov(residual, x0, **options):
    """Solve residual(x) = 0 from x0 once (NewtonKrylov's options). Returns (x, info)."""
    with NewtonKrylov(residual, len(x0), **options) as solver:
        return solver.solve(x0)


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
