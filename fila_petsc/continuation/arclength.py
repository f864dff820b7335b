"""Pseudo-arclength continuation with a bordered, matrix-free corrector (PETSc SNES, GMRES).

Coordinates of a step: X = (u, s) with u the branch unknowns in the chart about the last point and
s = lam / lam_scale the scaled parameter. The predictor is X_k + ds t_k, t_k the secant of the last two
points (the first step moves the parameter alone); the corrector solves
    [ G(u, lam) ;  t_k . (X - X_pred) ] = 0
where the arclength row leaves the period out (`in_norm`). Step control: the step grows by 1.5 after an
easy correction (<= 2 Newton steps) and shrinks by 0.5 after a hard one (>= 5) or a large predictor
error (> ds/2), and is halved and retried after a failure, down to ds_min; a predictor error over ds
that halving leaves about the same is the secant's direction's, and that correction is taken. Folds are passed
because the parameter is an unknown.
"""
from dataclasses import dataclass

import numpy as np

from ..model.params import ParameterError
from ..problems.point import Point
from ..solvers.newton import newton_krylov


class CorrectorFailure(RuntimeError):
    pass


# a predictor error over ds that stays within these factors when ds is halved is the secant's
# direction's: off a Hopf point of a fixed-step map the first secant runs from the steady state to an
# orbit whose branch the discretisation has moved (by 0.09 in f at (3pi/4, 1, 140.2), 8 segments of 20
# steps), nearly across the branch. One that grows as ds falls is a corrector landing on another branch
# a fixed distance away (error/ds doubles): still refused.
DIRECTION_ERROR = (0.8, 1.25)


def param_scale(name, chosen=0.0):
    """Units of the parameter `name` per unit of arclength: `chosen` if set, else 10 for f (K_B/L^2, tens
    to hundreds) and an array's spacing (a, tens to hundreds), and 1 for kappa0 and beta."""
    return chosen or (10.0 if name in ("f", "spacing") else 1.0)


def weighted_norm(x, mask):
    return float(np.linalg.norm(x[np.append(mask, True)]))


@dataclass
class Start:
    """A branch's first point (a Point; a torus's a TorusPoint) and how the first step leaves it: along
    `tangent` (in the point's chart, parameter last; None: along the parameter alone), with
    `phase_vector` as the phase condition's normal where the flow vanishes (the trivial orbit at a Hopf
    point), and, for a branch born at a located bifurcation, that bifurcation's parameter `bracket`."""
    point: Point
    tangent: np.ndarray = None
    phase_vector: np.ndarray = None
    bracket: tuple = None

    @property
    def born_at_bifurcation(self):
        return self.tangent is not None


def correct(problem, base, X_pred, tangent, lam_scale, phase_vector=None, prefix="cont_", max_it=10, comm=None):
    """Newton-Krylov on the bordered system from X_pred (the problem's corrector tolerances and
    difference Jacobian). Returns (X, iterations)."""
    G = problem.residual_function(base, phase_vector)
    mask = np.append(problem.in_norm, True)
    t = np.where(mask, tangent, 0.0)

    def H(X):
        return np.append(G(X[:-1], X[-1] * lam_scale), t @ (X - X_pred))

    n = len(X_pred)
    tol = problem.corrector_tolerances(n)
    try:
        jacobian = problem.corrector_jacobian(H, n, base, phase_vector, t, lam_scale)
        Xa, info = newton_krylov(H, X_pred, prefix=prefix, tolerances=tol, max_it=max_it, jacobian=jacobian,
                                 comm=comm, preconditioner=problem.preconditioner())
        rn = float(np.max(np.abs(H(Xa))))
    except ParameterError as err:           # a wild Newton trial, not a bad option: a failed step
        raise CorrectorFailure(f"corrector: a trial left the parameter's range ({err})") from None
    reason, its = info["reason"], info["iterations"]
    accuracy = problem.accuracy.target
    if reason <= 0 and not rn <= accuracy:       # a line search stalled at the target is still converged
        failed = getattr(jacobian, "failure", None)
        raise CorrectorFailure(f"corrector: {info['snes_reason']} after {its} Newton steps, |H|_inf = {rn:.2e}"
                               + (f"; a Jacobian product failed: {failed}" if failed else ""))
    return Xa, its


class Continuation:
    """Steps along one branch; `step()` returns the next point or raises CorrectorFailure at ds_min."""

    def __init__(self, problem, start, direction, ds, ds_min, ds_max, lam_scale=1.0):
        self.problem, self.ds, self.ds_min, self.ds_max, self.lam_scale = problem, ds, ds_min, ds_max, lam_scale
        self.start = start
        self.points = [start.point]
        self.direction = float(np.sign(direction)) or 1.0
        self.tangent = None

    def secant(self):
        """The unit tangent of the next step: the secant of the last two points."""
        pb = self.problem
        cur = self.points[-1]
        if len(self.points) < 2:
            # the first step: along the start's tangent (a Hopf branch grows in amplitude first) or the
            # parameter alone
            t = self.start.tangent if self.start.tangent is not None else np.append(np.zeros(pb.nu), self.direction)
            t = np.array(t, dtype=float)
            return t / weighted_norm(t, pb.in_norm)
        prev = self.points[-2]
        d = np.append(pb.unknowns(cur) - pb.chart(prev, cur), (cur.lam - prev.lam) / self.lam_scale)
        return d / weighted_norm(d, pb.in_norm)

    def step(self):
        pb = self.problem
        cur = self.points[-1]
        t = self.secant()
        X0 = np.append(pb.unknowns(cur), cur.lam / self.lam_scale)
        ds = self.ds
        rejected = None                   # error / ds of the last correction rejected for its predictor error
        while True:
            X_pred = X0 + ds * t          # the period is predicted too, but not in the arclength row
            try:
                X, its = correct(pb, cur, X_pred, t, self.lam_scale, self.phase_vector(cur))
                ratio = weighted_norm(X - X_pred, pb.in_norm) / ds
                # the secant predictor errs by O(ds^2), so its error over ds halves with ds; one that does
                # not is the secant's direction's error, which no smaller step cures: that point stands
                # (DIRECTION_ERROR). The first step has no secant yet.
                off_direction = (rejected is not None
                                 and DIRECTION_ERROR[0] * rejected < ratio < DIRECTION_ERROR[1] * rejected)
                if len(self.points) > 1 and ratio > 0.5 and ds > self.ds_min and not off_direction:
                    rejected = ratio
                    raise CorrectorFailure(f"predictor error {ratio * ds:.2e} > ds/2 = {ds / 2:.2e}")
                break
            except CorrectorFailure as err:
                if ds / 2 < self.ds_min:
                    raise CorrectorFailure(f"step size below ds_min = {self.ds_min:g}: {err}") from None
                ds /= 2
        point = pb.point_from(cur, X[:-1], X[-1] * self.lam_scale)
        point.ds, point.newton = ds, its
        self.ds = self.next_ds(ds, its)
        self.tangent = t
        self.points.append(point)
        return point

    def phase_vector(self, base):
        """The start's phase vector for corrections about the start point itself, else None."""
        return self.start.phase_vector if base is self.start.point else None

    def next_ds(self, ds, newton_steps):
        """Step after a correction of ds that took newton_steps."""
        return min(self.ds_max, ds * (1.5 if newton_steps <= 2 else 0.5 if newton_steps >= 5 else 1.0))

    def corrected_at(self, sigma):
        """The point at arclength sigma * ds_last beyond the second-last point (for bisection)."""
        pb = self.problem
        base = self.points[-2]
        t = self.tangent
        ds = self.points[-1].ds * sigma
        X0 = np.append(pb.unknowns(base), base.lam / self.lam_scale)
        X_pred = X0 + ds * t
        X, _ = correct(pb, base, X_pred, t, self.lam_scale, self.phase_vector(base))
        return pb.point_from(base, X[:-1], X[-1] * self.lam_scale)
