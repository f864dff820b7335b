"""Derivatives of the shooting residual through the tangent-linear flow (integrate/tangent.py).

The residual's rows are y_j (-) x_{j+1} with y_j = Phi_{T/M}(x_j), x_j = b_j (+) w_j. Its derivative
along (v, v_T): the chart's lab rotation of x_j is dexp_{w_j}(v_j); the tangent flow carries it, with
the step's change v_T tau / steps, to the lab rotation dy_j of y_j; and with r_j = y_j (-) x_{j+1},
    d r_j = dexp^{-1}_{r_j}(dy_j) - dexp^{-1}_{r_j}(R(r_j) dx_{j+1}),   R(r) the rotation of qexp(r),
since qexp(r + d r) = qexp(dy) qexp(r) qexp(-dx) to first order (so R(r) dx is dx seen from y's side).
A mirror orbit's last row closes on S x_0, whose lab rotation is sigma dx_0, and is seen through sigma
(the problem's next_station, next_station_tangent and closing_row).
No difference of a flow is taken, so no perturbation grows with the flow."""
import numpy as np

from ..integrate.tangent import TangentFailure, difference_tangent, perturb_tangent


def shell_mult(ctx, x, y):
    """y = ctx.apply(x) inside a PETSc solve; a tangent step that failed gives NaN (the Krylov solve then
    stops with a reason) and its message in ctx.failure, where an exception would lose it."""
    try:
        y.array = ctx.apply(x.array_r)
    except TangentFailure as err:
        ctx.failure = str(err)
        y.set(float("nan"))


class SegmentFlows:
    """The recorded flows of segments from their starts x_j over T/M (the problem's recorded_segment:
    reused where the residual has just integrated them), each kept on the rank that integrates it (the
    problem's over_segments spreads segments over ranks)."""

    def __init__(self, problem, fil):
        self.problem, self.fil = problem, fil
        self.flows = {}

    def record_one(self, j, x_j, T):
        self.flows[j] = self.problem.recorded_segment(self.fil, x_j, T)
        return self.flows[j].q

    def record(self, x, T):
        return self.problem.over_segments(lambda j: self.record_one(j, x[j], T))

    def tangent(self, j, dw, dT):
        """The lab rotations of segment j's end along lab rotations dw of its start and dT of the period."""
        return self.flows[j].apply(dw, dT * self.problem.tau / self.problem.steps)


class ShootingTangent:
    """MatPython context of the shooting residual's Jacobian at X (set_base), about the base stations
    with the phase normal fhat."""

    def __init__(self, problem, fil, stations, fhat):
        self.problem, self.fil, self.stations, self.fhat = problem, fil, stations, fhat
        self.failure = None

    def set_base(self, X):
        fil, M, n = self.fil, self.problem.segments, self.fil.ndof
        self.X = np.array(X)
        self.x = [fil.perturb(self.stations[j], X[j * n:(j + 1) * n]) for j in range(M)]
        self.flows = SegmentFlows(self.problem, fil)
        ends = self.flows.record(self.x, X[-1])
        self.r = [fil.difference(ends[j], self.problem.next_station(fil, self.x, j)) for j in range(M)]

    def apply(self, V):
        fil, M, n, X = self.fil, self.problem.segments, self.fil.ndof, self.X
        dx = [perturb_tangent(fil, X[j * n:(j + 1) * n], V[j * n:(j + 1) * n]) for j in range(M)]

        def row(j):
            dy = self.flows.tangent(j, dx[j], V[-1])
            p = self.problem
            return p.closing_row(fil, difference_tangent(fil, self.r[j], dy, p.next_station_tangent(fil, dx, j)), j)
        return np.concatenate(self.problem.over_segments(row) + [[self.fhat @ V[:n]]])

    def mult(self, mat, x, y):
        shell_mult(self, x, y)


class BorderedTangent:
    """MatPython context of the continuation corrector's Jacobian of H(X) = [G(u, s lam_scale);
    border . (X - X_pred)], X = (u, s): the shooting part through ShootingTangent, the parameter column
    by central differences of H in s with step h (two residuals per Newton point)."""

    def __init__(self, problem, H, stations, fhat, border, lam_scale, h):
        self.problem, self.H, self.stations, self.fhat = problem, H, stations, fhat
        self.border, self.lam_scale, self.h = border, lam_scale, h
        self.failure = None

    def set_base(self, X):
        self.inner = ShootingTangent(self.problem, self.problem.filament(X[-1] * self.lam_scale),
                                     self.stations, self.fhat)
        self.inner.set_base(X[:-1])
        e = np.zeros_like(X)
        e[-1] = self.h
        self.dlam = (self.H(X + e)[:-1] - self.H(X - e)[:-1]) / (2 * self.h)

    def apply(self, V):
        return np.append(self.inner.apply(V[:-1]) + V[-1] * self.dlam, self.border @ V)

    def mult(self, mat, x, y):
        shell_mult(self, x, y)


class SegmentTangent:
    """Shell-ready context of D Phi_{T/M} at station b_j, from the chart at b_j to the chart at b_{j+1}
    (a Floquet block; the last block of a mirror orbit to the chart at b_0 through S); its flow is recorded on first use, on the rank that uses it."""

    def __init__(self, problem, fil, point, j):
        self.problem, self.fil, self.point, self.j = problem, fil, point, j
        self.flows = None
        self.failure = None

    def apply(self, w):
        """The product, or NaN where a tangent step failed (its message in .failure): the eigensolver
        then stops, and the Floquet layer reports the failure."""
        p, fil, j = self.problem, self.fil, self.j
        try:
            if self.flows is None:
                b = p.stations(self.point)
                self.flows = SegmentFlows(p, fil)
                end = self.flows.record_one(j, b[j], self.point.T)
                self.r = fil.difference(end, p.next_station(fil, b, j))
            dy = self.flows.tangent(j, perturb_tangent(fil, np.zeros_like(w), w), 0.0)
        except TangentFailure as err:
            self.failure = str(err)
            return np.full_like(w, np.nan)
        return p.closing_row(fil, difference_tangent(fil, self.r, dy), j)

    def mult(self, mat, x, y):
        y.array = self.apply(x.array_r)
