"""The geometric BDF2 integrator (model.md, Schoeller et al. 2021) on the compiled core.

The step's nonlinear system and its unknowns are documented in bdf2_ref.py (the NumPy reference).
Broyden's method starts from an approximate Jacobian: the forward-difference Jacobian of the residual
with the mobility frozen at the start, LU-factored and reused while Broyden converges quickly (it is
rebuilt when a step needs more than `rebuild_after` iterations, when the scheme's coefficients change,
and before a retry of a failed step). Every decision depends on the trajectory alone, so the time-T
map is deterministic, bit for bit.

Step size: fixed, so that the time-T map is smooth in its initial state (an adaptive step choice is
not). Each step reports a local error estimate (Milne's device: the corrector against the quadratic
predictor), and the run reports its largest and accumulated values.
"""
from dataclasses import dataclass

import numpy as np

from .. import _core

# the scheme's coefficients (a1, a2, b, g), see bdf2_ref.py; backward Euler starts it
BDF2 = (4 / 3, -1 / 3, 2 / 3, 1 / 3)
BACKWARD_EULER = (1.0, 0.0, 1.0, 0.0)

# Milne's constant for BDF2 against the quadratic extrapolation predictor: C/(1 + C), C = 2/9.
MILNE = (2 / 9) / (1 + 2 / 9)


class StepFailure(RuntimeError):
    """A time step whose nonlinear solve did not converge."""


@dataclass(frozen=True)
class StepProblem:
    """What one step's residual depends on besides its unknowns (bdf2_ref.residual); the compiled
    core reads it by these names."""
    qn: np.ndarray           # (N, 4) orientations at step n
    un: np.ndarray           # (ndof,) increment of step n
    Yn: np.ndarray           # (N, 3) centres at step n
    Ynm1: np.ndarray         # and at step n - 1
    extra_force: object      # (N, 3) or None
    dt: float
    coeffs: tuple            # (a1, a2, b, g): BDF2 or BACKWARD_EULER


class BDF2Integrator:
    """Fixed-step geometric BDF2 for one Filament; times in code units."""

    def __init__(self, filament, dt, tol=1e-10, maxit=50, rebuild_after=6):
        if not dt > 0:
            raise ValueError(f"time step {dt} must be > 0")
        if not tol > 0:
            raise ValueError(f"Broyden tolerance {tol} must be > 0")
        self.fil = filament
        self.dt = float(dt)
        self.tol = float(tol)
        self.maxit = int(maxit)
        self.rebuild_after = int(rebuild_after)
        n = filament.p.N * filament.ncomp
        self.J = np.empty((n, n))
        self.piv = np.empty(n, dtype=np.intc)

    def start(self, q0, t0=0.0):
        f = self.fil
        self.q = f.canonical(q0)
        self.Y = f.positions(self.q)
        self.Yprev = self.Y.copy()
        self.u = np.zeros(f.ndof)       # increment of the last step
        self.uprev = np.zeros(f.ndof)   # and of the one before
        self.lam = f.velocities(self.q)[1]
        self.n = 0
        self.t = t0
        self.iters = 0
        self.total_iters = 0
        self.jacobians = 0
        self.lte = np.nan
        self.lte_max = 0.0
        self.lte_sum = 0.0
        self._coeffs = None

    _STATE = ("q", "u", "uprev", "lam", "Y", "Yprev", "J", "piv")
    _SCALARS = ("n", "t", "iters", "total_iters", "jacobians", "lte_max", "lte_sum")

    def state(self):
        """Everything the next step depends on (for checkpoints): restoring it continues bit for bit."""
        out = {k: getattr(self, k) for k in self._STATE}
        out.update({k: getattr(self, k) for k in self._SCALARS})
        return out

    def restore(self, state):
        self.start(state["q"])
        for k in self._STATE:
            if k in ("J", "piv"):
                getattr(self, k)[...] = state[k]
            else:
                setattr(self, k, np.array(state[k], dtype=float))
        for k in self._SCALARS:
            setattr(self, k, type(getattr(self, k))(state[k]))
        # the coefficients of the last factorisation follow from the step count
        self._coeffs = None if self.n == 0 else (BACKWARD_EULER if self.n == 1 else BDF2)

    def _problem(self, coeffs, extra_force):
        ef = None if extra_force is None else np.ascontiguousarray(extra_force, dtype=float)
        return StepProblem(qn=self.q, un=self.u, Yn=self.Y, Ynm1=self.Yprev, extra_force=ef, dt=self.dt,
                           coeffs=coeffs)

    def _solve(self, problem, z, q_out, Y_out):
        return _core.step_solve(self.fil.core_params, problem, z, self.J, self.piv, self.tol, self.maxit,
                                q_out, Y_out)

    def step(self, extra_force=None):
        """Advance one step of dt; raises StepFailure with the reason if Broyden fails."""
        coeffs = BACKWARD_EULER if self.n == 0 else BDF2
        pred = 2 * self.u - self.uprev if self.n >= 2 else self.u.copy()
        z0 = np.concatenate([self.lam, pred])
        problem = self._problem(coeffs, extra_force)
        if coeffs != self._coeffs or self.iters > self.rebuild_after:
            self._factor(problem, z0)
        z = z0.copy()
        q, Y = np.empty_like(self.q), np.empty_like(self.Y)
        status, iters, rnorm = self._solve(problem, z, q, Y)
        if status != 0:
            self._factor(problem, z0)
            z = z0.copy()
            status, iters2, rnorm = self._solve(problem, z, q, Y)
            iters += iters2
            if status != 0:
                why = "non-finite residual" if status == 2 else f"no convergence in {self.maxit} iterations"
                raise StepFailure(f"BDF2 step {self.n + 1} (t = {self.t + self.dt:.6g}) failed: {why}, "
                                  f"|R|_inf = {rnorm:.3e} > tol {self.tol:g}; try a smaller time step")
        nl = self.fil.nlam
        u = z[nl:]
        if self.n >= 2:
            self.lte = MILNE * float(np.max(np.abs(u - pred)))
            self.lte_max = max(self.lte_max, self.lte)
            self.lte_sum += self.lte
        self.q = q
        self.Yprev, self.Y = self.Y, Y
        self.uprev, self.u = self.u, u.copy()
        self.lam = z[:nl].copy()
        self.n += 1
        self.t += self.dt
        self.iters = iters
        self.total_iters += iters
        return self.q

    def _factor(self, problem, z0):
        if _core.step_factor(self.fil.core_params, problem, z0, self.J, self.piv) != 0:
            raise StepFailure(f"approximate Jacobian is singular at step {self.n + 1}")
        self._coeffs = problem.coeffs
        self.jacobians += 1


def flow_map(filament, q0, T, nsteps, **solver):
    """The time-T map Phi_T(q0) with nsteps fixed steps of T/nsteps (code units), deterministic."""
    integ = BDF2Integrator(filament, T / nsteps, **solver)
    integ.start(q0)
    for _ in range(nsteps):
        integ.step()
    return integ.q
