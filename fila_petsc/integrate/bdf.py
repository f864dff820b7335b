"""Fixed-step geometric BDF integrators of order 2 to 6 (model.md; BDF2 is Schoeller et al. 2021's).

A step of order k solves y^{n+1} = sum_j a_j y^{n+1-j} + b dt f^{n+1} for the new multipliers and the
Lie-algebra increments u about q^n (q^{n+1}_i = qexp(u_i) (x) q^n_i): the centres Y take the formula as it
stands, the orientations in the chart about q^n, where the older sets are the offsets W_j = q^{n-j} (-) q^n
and the flow is dw/dt = dexpinv_w(Omega). In a fixed smooth chart the formula keeps its order (for
BDF2, W_1 = -u^n: the scheme of model.md). The residual and its unknowns are documented in bdf_ref.py
(the NumPy reference).

Start: the first k - 1 steps by backward Euler extrapolated in its step (levels of 1 .. k - 1 substeps
combined by the Aitken-Neville weights at h = 0, in the chart at the finest level), a one-step method
of order k - 1 whose local errors O(dt^k) leave the formula's order intact (for k = 2: one backward-Euler
step). Backward Euler's error has a full power series in dt and no parasitic roots, which an
extrapolated BDF2 start would have.

Broyden's method starts from an approximate Jacobian: the forward-difference Jacobian of the residual
with the mobility frozen at the start, LU-factored and reused while Broyden converges quickly, one per
kind of step (the formula's, and each start level's backward Euler with dt/j); rebuilt when its last
step needed more than `rebuild_after` iterations, and before a retry of a failed step. Every decision depends on the trajectory alone, so the time-T map is
deterministic, bit for bit; fixed steps keep it smooth in its initial state (an adaptive step choice
would not). Each formula step reports a local error estimate (Milne's device: the corrector against
the extrapolation of the last k + 1 sets), and the run its largest and accumulated values.
"""
from dataclasses import dataclass
from fractions import Fraction
from math import comb

import numpy as np

from .. import _core


def _bdf_formula(k):
    """(a_1..a_k, b) of the k-step BDF with constant steps: the derivative at t^{n+1} of the polynomial
    through the last k + 1 points, sum_{m=1}^k (1/m) nabla^m y^{n+1} = dt f^{n+1}, solved for y^{n+1}."""
    c = [Fraction(0)] * (k + 1)            # coefficients of y^{n+1-j} in sum_m nabla^m / m
    for m in range(1, k + 1):
        for j in range(m + 1):
            c[j] += Fraction((-1) ** j * comb(m, j), m)
    return tuple(float(-c[j] / c[0]) for j in range(1, k + 1)), float(1 / c[0])


ORDERS = tuple(range(2, _core.BDF_MAX + 1))
FORMULAS = {k: _bdf_formula(k) for k in range(1, _core.BDF_MAX + 1)}   # k = 1: backward Euler


def start_weights(levels):
    """Aitken-Neville weights at h = 0 of backward Euler with 1 .. levels substeps (h_j = 1/j)."""
    h = [Fraction(1, j) for j in range(1, levels + 1)]
    w = []
    for j, hj in enumerate(h):
        c = Fraction(1)
        for i, hi in enumerate(h):
            if i != j:
                c *= hi / (hi - hj)
        w.append(float(c))
    return tuple(w)


def extrapolation_weights(m):
    """Weights of the sets X_0..X_m (the most recent first) in the polynomial extrapolation of m + 1
    equally spaced sets to the next step: sum_j (-1)^j C(m + 1, j + 1) X_j."""
    return np.array([(-1) ** j * comb(m + 1, j + 1) for j in range(m + 1)], dtype=float)


def milne(order):
    """Milne's constant C/(1 + C), C = b/(k + 1) the formula's error constant against an extrapolation
    predictor of the same order (error constant 1)."""
    c = FORMULAS[order][1] / (order + 1)
    return c / (1 + c)


class StepFailure(RuntimeError):
    """A time step whose nonlinear solve did not converge."""


@dataclass(frozen=True)
class StepProblem:
    """What one step's residual depends on besides its unknowns (bdf_ref.residual); the compiled core
    reads it by these names."""
    qn: np.ndarray           # (N, 4) orientations the increments are taken about
    Htr: np.ndarray          # (N, 3) the formula's history of the centres, sum_j a_j Y^{n+1-j}
    Hrot: np.ndarray         # (ndof,) and of the orientations, sum_{j>=1} a_{j+1} W_j in the chart about qn
    extra_force: object      # (N, 3) or None
    dt: float
    b: float


@dataclass(frozen=True)
class FormulaStep:
    """A solved formula step as the tangent needs it: the problem, the solution z, the order, the
    coefficients and the chart offsets (order - 1, ndof) its rotational history was made of."""
    problem: StepProblem
    z: np.ndarray
    order: int
    a: tuple
    offsets: np.ndarray


@dataclass(frozen=True)
class StartStep:
    """One extrapolated backward-Euler step: each level's substeps (FormulaSteps, level j has j), the
    levels' weights, the chart offsets of the coarser levels' ends from the finest one's, and their
    weighted sum, the correction that turns the finest end into the step's."""
    levels: list
    weights: tuple
    offsets: list
    correction: np.ndarray


class BDFIntegrator:
    """Fixed-step geometric BDF of the given order for one Filament (or a FilamentArray: the model whose
    step_storage, step_factor, step_solve and step_checkpoint it asks); times in code units. The first
    start_steps steps (at least, and by default, order - 1) are extrapolated backward Euler. With
    record=True every step is kept (.recorded_start, .recorded_steps) for RecordedFlow."""

    def __init__(self, filament, dt, order=2, tol=1e-10, maxit=50, rebuild_after=6, record=False, start_steps=None):
        if not dt > 0:
            raise ValueError(f"time step {dt} must be > 0")
        if not tol > 0:
            raise ValueError(f"Broyden tolerance {tol} must be > 0")
        if order not in ORDERS:
            raise ValueError(f"BDF order {order}: allowed {ORDERS[0]}..{ORDERS[-1]}")
        self.fil = filament
        self.dt = float(dt)
        self.order = int(order)
        a, self.b = FORMULAS[self.order]
        self.a = np.array(a)
        self.extrapolation = [extrapolation_weights(m) for m in range(self.order + 1)]
        self.milne = milne(self.order)
        self.start_weights = start_weights(self.order - 1)
        self.tol = float(tol)
        self.maxit = int(maxit)
        self.rebuild_after = int(rebuild_after)
        self.record = bool(record)
        self.start_count = self.order - 1 if start_steps is None else max(int(start_steps), self.order - 1)
        # one factorised approximate Jacobian per kind of step: slot 0 the formula's, slot j backward
        # Euler's with dt/j (the start's level j); slot_iters[s]: the last iterations on it, -1 unfactored
        self.J, self.piv = filament.step_storage(self.order)

    def start(self, q0, t0=0.0):
        f = self.fil
        q = f.canonical(q0)
        self.history = np.array([q])                  # orientation sets, the most recent first
        self.centres = np.array([f.positions(q)])
        self.lams = np.array([f.velocities(q)[1]])    # the multipliers of the sets held, for the guess
        self.start_rate = np.zeros(f.ndof)           # the last start substep's increment per unit time
        self.n = 0
        self.t = t0
        self.iters = 0
        self.total_iters = 0
        self.jacobians = 0
        self.lte = np.nan
        self.lte_max = 0.0
        self.lte_sum = 0.0
        self.slot_iters = np.full(self.order, -1)
        self.recorded_start, self.recorded_steps = [], []

    @property
    def q(self):
        return self.history[0]

    @property
    def Y(self):
        return self.centres[0]

    @property
    def lam(self):
        return self.lams[0]

    _STATE = ("history", "centres", "lams", "start_rate", "J", "piv", "slot_iters")
    _SCALARS = ("n", "t", "iters", "total_iters", "jacobians", "lte_max", "lte_sum")

    def state(self):
        """Everything the next step depends on (for checkpoints): restoring it continues bit for bit."""
        out = {k: getattr(self, k) for k in self._STATE}
        out["J"], out["piv"] = self.fil.step_checkpoint(self.J, self.piv)     # an array's: every rank's blocks
        out.update({k: getattr(self, k) for k in self._SCALARS})
        out["order"] = self.order
        return out

    def restore(self, state):
        if int(state["order"]) != self.order:
            raise ValueError(f"a checkpoint of BDF order {int(state['order'])} cannot continue order {self.order}")
        missing = [k for k in self._STATE + self._SCALARS if k not in state]
        if missing:
            raise ValueError(f"the checkpoint lacks {', '.join(missing)} (written by another version of the "
                             "integrator): start afresh")
        self.start(state["history"][0])
        for k in self._STATE:
            if k in ("J", "piv", "slot_iters"):
                getattr(self, k)[...] = state[k]
            else:
                setattr(self, k, np.array(state[k], dtype=float))
        for k in self._SCALARS:
            setattr(self, k, type(getattr(self, k))(state[k]))

    def step(self, extra_force=None):
        """Advance one step of dt; raises StepFailure with the reason if Broyden fails."""
        if self.n < self.start_count:
            q, Y, lam = self._start_step(extra_force)
        else:
            q, Y, lam = self._formula_step(extra_force)
        keep = self.order + 1
        self.history = np.concatenate([q[None], self.history[:keep - 1]])
        self.centres = np.concatenate([Y[None], self.centres[:keep - 1]])
        self.lams = np.concatenate([lam[None], self.lams[:keep - 1]])
        self.n += 1
        self.t += self.dt
        return self.q

    def _offsets(self, count):
        """W_j = q^{n-j} (-) q^n for j = 1..count, (count, ndof)."""
        return self.fil.difference(self.history[1:count + 1], self.history[0])

    def formula_problem(self, extra_force=None):
        """The next formula step's StepProblem, the Broyden guess z0 (the extrapolation of the sets held
        and of their multipliers, which follow the flow smoothly: the last step's multipliers alone are
        O(dt) off, which cost Broyden several iterations a step and the approximate Jacobian its reuse),
        the chart offsets, and whether the guess is of order k."""
        k, a = self.order, self.a
        W = self._offsets(min(k, len(self.history) - 1))
        m = len(W)
        weights = self.extrapolation[m]
        Htr = a @ self.centres[:k].reshape(k, -1)
        Hrot = a[1:] @ W[:k - 1]
        pred = weights[1:] @ W                 # W_0 = 0
        lam = weights @ self.lams[:m + 1]
        ef = None if extra_force is None else np.ascontiguousarray(extra_force, dtype=float)
        problem = StepProblem(qn=self.q, Htr=Htr.reshape(-1, 3), Hrot=Hrot,
                              extra_force=ef, dt=self.dt, b=self.b)
        return problem, np.concatenate([lam, pred]), W, m == k

    def _formula_step(self, extra_force):
        problem, z0, W, full = self.formula_problem(extra_force)
        nl, k = self.fil.nlam, self.order
        # retried from the last step's multipliers: over steps too coarse for the extrapolation it can
        # throw them far off (it did at 25 BDF5 steps per tau)
        z, q, Y = self._solve(problem, z0, 0, retry_lam=self.lam)
        if full:
            self.lte = self.milne * float(np.max(np.abs(z[nl:] - z0[nl:])))
            self.lte_max = max(self.lte_max, self.lte)
            self.lte_sum += self.lte
        if self.record:
            self.recorded_steps.append(FormulaStep(problem, z, k, tuple(self.a), np.ascontiguousarray(W[:k - 1])))
        return q, Y, z[:nl].copy()

    def _start_step(self, extra_force):
        """Backward Euler with 1 .. order - 1 substeps from the current state, extrapolated; its lte the
        size of the extrapolation's correction to the finest level (rad). Each substep's guess is the
        last substep's increment rate times its step (zero before any: an Euler guess dt Omega would
        overshoot the stiff modes of a rough start by |lambda dt|, which backward Euler has damped)."""
        f, levels = self.fil, self.order - 1
        ef = None if extra_force is None else np.ascontiguousarray(extra_force, dtype=float)
        ends, recorded, lam = [], [], None
        for j in range(1, levels + 1):
            q, Y, lam_j = self.q, self.Y, self.lam
            substeps = []
            dt = self.dt / j
            for _ in range(j):
                problem = StepProblem(qn=q, Htr=Y, Hrot=np.zeros(f.ndof), extra_force=ef, dt=dt, b=1.0)
                z, q, Y = self._solve(problem, np.concatenate([lam_j, self.start_rate * dt]), j)
                lam_j = z[:f.nlam].copy()
                self.start_rate = z[f.nlam:] / dt
                if self.record:
                    substeps.append(FormulaStep(problem, z, 1, (1.0,), np.zeros((0, f.ndof))))
            ends.append(q)
            recorded.append(substeps)
            lam = lam_j
        offsets = [f.difference(e, ends[-1]) for e in ends[:-1]]
        s = np.zeros(f.ndof)
        for c, r in zip(self.start_weights, offsets):
            s += c * r
        q = f.perturb(ends[-1], s) if offsets else ends[-1]
        if self.record:
            self.recorded_start.append(StartStep(recorded, self.start_weights, offsets, s))
        if offsets:
            self.lte = float(np.max(np.abs(s)))
        return q, f.positions(q), lam

    def _solve(self, problem, z0, slot, retry_lam=None):
        """Broyden from z0 on the slot's approximate Jacobian; after a failure once more, on one factorised
        at the retry's guess: z0, its multipliers replaced by retry_lam if given."""
        if not 0 <= self.slot_iters[slot] <= self.rebuild_after:
            self._factor(problem, z0, slot)
        z = z0.copy()
        q, Y = np.empty_like(self.q), np.empty_like(self.Y)
        status, iters, rnorm = self._core_solve(problem, z, q, Y, slot)
        if status != 0:
            if retry_lam is not None:
                z0 = np.concatenate([retry_lam, z0[self.fil.nlam:]])
            self._factor(problem, z0, slot)
            z = z0.copy()
            status, iters2, rnorm = self._core_solve(problem, z, q, Y, slot)
            iters += iters2
            if status != 0:
                why = "non-finite residual" if status == 2 else f"no convergence in {self.maxit} iterations"
                raise StepFailure(f"BDF{self.order} step {self.n + 1} (t = {self.t + self.dt:.6g}) failed: "
                                  f"{why}, |R|_inf = {rnorm:.3e} > tol {self.tol:g}; try a smaller time step")
        self.iters = self.slot_iters[slot] = iters
        self.total_iters += iters
        return z, q, Y

    def _core_solve(self, problem, z, q_out, Y_out, slot):
        return self.fil.step_solve(problem, z, self.J[slot], self.piv[slot], self.tol, self.maxit, q_out, Y_out)

    def _factor(self, problem, z0, slot):
        if self.fil.step_factor(problem, z0, self.J[slot], self.piv[slot]) != 0:
            raise StepFailure(f"approximate Jacobian is singular at step {self.n + 1}")
        self.jacobians += 1


def flow_map(filament, q0, T, nsteps, order=2, **solver):
    """The time-T map Phi_T(q0) with nsteps fixed steps of T/nsteps (code units), deterministic."""
    integ = BDFIntegrator(filament, T / nsteps, order, **solver)
    integ.start(q0)
    for _ in range(nsteps):
        integ.step()
    return integ.q
