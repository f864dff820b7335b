"""A symmetric positive definite system solved by PETSc KSP matrix-free, built once and solved many times:
an array's constraint system G M G^T lambda = b (model/array.py), its operator one coupled mobility
product and its preconditioner each filament's own constraint factorisation.

Options prefix `array_constraint_` (`-array_constraint_ksp_type`, `-array_constraint_ksp_monitor`, ...,
by setFromOptions); the defaults are conjugate gradients, the preconditioner applied, converged once the
true residual |b - A x| is at most rtol |b| from a zero start."""
import numpy as np

from ..petsc_env import petsc

PREFIX = "array_constraint_"


class _Operator:
    """The Python context of the shell matrix: the current operator function."""

    def __init__(self):
        self.function = None

    def mult(self, mat, x, y):
        y.array[:] = self.function(x.array_r)


class _Preconditioner:
    """The Python context of the shell preconditioner: the current preconditioning function."""

    def __init__(self):
        self.function = None

    def apply(self, pc, x, y):
        y.array[:] = self.function(x.array_r)


class KrylovFailure(ArithmeticError):
    """The Krylov solve diverged or ran out of iterations (its reason and residual said)."""


class SymmetricSolve:
    """Solves A x = b for functions A and precondition (numpy vectors of size n), on this process alone."""

    def __init__(self, n, rtol, maxit):
        PETSc = petsc()
        self.n = n
        self.operator, self.preconditioner = _Operator(), _Preconditioner()
        comm = PETSc.COMM_SELF
        self.A = PETSc.Mat().createPython([n, n], context=self.operator, comm=comm)
        self.A.setUp()
        self.ksp = PETSc.KSP().create(comm)
        self.ksp.setOptionsPrefix(PREFIX)
        self.ksp.setOperators(self.A)
        self.ksp.setType(PETSc.KSP.Type.CG)
        self.ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
        self.ksp.setTolerances(rtol=rtol, atol=0.0, max_it=maxit)
        pc = self.ksp.getPC()
        pc.setType(PETSc.PC.Type.PYTHON)
        pc.setPythonContext(self.preconditioner)
        self.ksp.setFromOptions()
        self.x, self.b = self.A.createVecs()
        self.PETSc = PETSc

    def destroy(self):
        for obj in (self.ksp, self.A, self.x, self.b):
            obj.destroy()

    def solve(self, A, b, precondition):
        """(x, iterations); KrylovFailure where the solve did not converge."""
        self.operator.function, self.preconditioner.function = A, precondition
        if not np.any(b):
            return np.zeros(self.n), 0
        self.b.array[:] = b
        self.x.set(0.0)
        self.ksp.solve(self.b, self.x)
        reason = self.ksp.getConvergedReason()
        if reason < 0:
            names = {v: k for k, v in vars(self.PETSc.KSP.ConvergedReason).items() if isinstance(v, int)}
            rnorm, bnorm = self.ksp.getResidualNorm(), float(np.linalg.norm(b))
            raise KrylovFailure(f"{names.get(reason, reason)} after {self.ksp.getIterationNumber()} iterations "
                                f"(relative residual {rnorm / bnorm:.1e}, asked {self.ksp.getTolerances()[0]:g}; "
                                f"-{PREFIX}ksp_* options)")
        return self.x.array_r.copy(), self.ksp.getIterationNumber()
