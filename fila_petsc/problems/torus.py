"""Invariant 2-tori of the flow as invariant circles of its time-T map.

On a torus the flow is conjugate to constant rotation of two angles. The curve where the first angle
is zero is brought back onto itself by the flow after T (the first angle's period), turned by 2 pi rho
(the second angle's advance over T): Phi_T(u(theta)) = u(theta + 2 pi rho). Unlike a Poincare section
the circle needs no hyperplane, and T is one number for the whole circle.

The circle is carried by its values at K (odd) equally spaced angles theta_k = 2 pi k / K, in one chart
about a reference state q_ref: x_k = q_ref (+) c_k, and between them by trigonometric interpolation
(W(shift): the K x K matrix that evaluates the interpolant of nodal values at theta_k + shift).
Unknowns X = (c_0 .. c_{K-1}, T, rho); residual (rad)
    r_k = Phi_T(x_k) (-) (q_ref (+) s_k),   s_k = sum_j W(2 pi rho)_kj c_j,     k = 0 .. K-1,
    p_flow  = sum_k g_k . (c_k - a_k),     p_angle = sum_k a'_k . (c_k - a_k),
the two phase conditions about an anchor circle a (the guess, or the last point of a continuation): the
circle's place along the flow (g the unit flow in the chart at the anchor's nodes) and the origin of
its angle (a' the anchor's unit angular derivative). The frequencies are f1 = 1/T and f2 = rho/T (mod
f1); the tip spectrum's modulation fm/f1 is rho or 1 - rho, whichever is at most 1/2.

The Jacobian is assembled exactly from the tangent-linear flows (integrate/tangent.py: n directions per
node, no difference of a flow), so an unstable torus costs what a stable one does; GMRES is
preconditioned by its inverse and takes one iteration. The nodes' flows are spread over the ranks of
`comm` (every rank runs the same solve). TorusProblem gives continuation/arclength.py its interface: a
point is a TorusPoint (problems/point.py: q_ref, c, T, rho, lam), all points of a branch in the chart
about one q_ref."""
import numpy as np

from ..integrate.bdf import StepFailure
from ..integrate.tangent import RecordedFlow, difference_tangent, perturb_tangent
from ..model.filament import Filament
from ..model.tau import relaxation_time
from ..solvers.accuracy import Accuracy, Tolerances
from ..solvers.newton import guarded
from ..solvers.parallel import shared
from .point import TorusPoint
from .steady import PARAMS


def interpolation_at(K, angles):
    """(W, dW/dangle) (len(angles), K): c(angle_l) = sum_j W[l, j] c_j for the trigonometric interpolant
    of nodal values c_j at theta_j = 2 pi j / K (K odd)."""
    if K % 2 == 0 or K < 3:
        raise ValueError(f"{K} nodes: an odd number >= 3 is needed")
    m = np.arange(-(K // 2), K // 2 + 1)
    phase = np.asarray(angles, dtype=float)[:, None] - 2 * np.pi * np.arange(K)[None, :] / K
    e = np.exp(1j * m[None, None, :] * phase[:, :, None])
    return e.real.sum(axis=2) / K, (1j * m * e).real.sum(axis=2) / K


def interpolation(K, shift):
    """(W, dW/dshift) (K, K): the interpolant of nodal values evaluated at theta_k + shift."""
    return interpolation_at(K, 2 * np.pi * np.arange(K) / K + shift)


class TorusProblem:
    """The invariant-circle equations of one filament family (params, `param` free) with K nodes in the
    chart about q_ref, each node's flow over T the fixed-step BDF of `order` with `steps` steps."""
    kind = "torus"

    def __init__(self, params, q_ref, nodes, param="f", steps=100, order=5, accuracy=Accuracy(), comm=None):
        if param not in PARAMS:
            raise ValueError(f"parameter {param!r}: allowed {PARAMS}")
        self.params, self.param, self.q_ref = params, param, np.array(q_ref)
        self.steps, self.order, self.accuracy, self.comm = int(steps), order, accuracy, comm
        self.tau = relaxation_time(params)
        self.K, self.n = int(nodes), params.ndof
        self.nu = self.K * self.n + 2
        self.in_norm = np.append(np.ones(self.K * self.n + 1, dtype=bool), False)   # T left out, rho in
        self.maps = 0                      # node flows integrated (all ranks')
        self._flows = {}                   # this rank's recorded flows, by node, at the last trial
        self._context = None

    def filament(self, lam=None):
        return Filament(self.params if lam is None else self.params.with_(**{self.param: float(lam)}))

    def lam(self):
        return float(getattr(self.params, self.param))

    # -- points and chart -----------------------------------------------------------------------
    def point(self, X, lam):
        return TorusPoint(self.q_ref, X[:-2].reshape(self.K, self.n).copy(), float(X[-2]), float(X[-1]), float(lam))

    def unknowns(self, point):
        return np.concatenate([point.c.ravel(), [point.T, point.rho]])

    def point_from(self, base, u, lam):
        return self.point(u, lam)

    def chart(self, point, base):
        return self.unknowns(point)        # one chart (about q_ref) for the whole branch

    def states(self, point):
        fil = self.filament(point.lam)
        return np.array([fil.perturb(self.q_ref, ck) for ck in point.c])

    # -- residual -------------------------------------------------------------------------------
    def chart_flow(self, fil, c):
        """The flow at q_ref (+) c seen in the chart: dc/dt = dexpinv_c(omega), omega the lab angular
        velocities."""
        omega = np.zeros((fil.p.N, 3))
        omega[1:] = fil.rotation_vectors(fil.rhs(fil.perturb(self.q_ref, c)))
        return difference_tangent(fil, c, omega)

    def phase_rows(self, fil, anchor, angle=None):
        """The two phase conditions' normals (K, n) about the anchor nodes: its unit flow, its unit
        angular derivative (or `angle`: the circle of a Neimark-Sacker vector about the collapsed circle
        of its orbit, which has none)."""
        if angle is None:
            _, dW = interpolation(self.K, 0.0)
            angle = dW @ anchor
        flow = np.array([self.chart_flow(fil, ck) for ck in anchor])
        return flow / np.linalg.norm(flow), angle / np.linalg.norm(angle)

    def _node(self, fil, k, x_k, T, blocks=None):
        """Node k's end Phi_T(x_k) (its flow recorded and kept on this rank); with blocks = (c_k, r_k,
        s_k), the derivatives of r_k along c_k (A), along s_k (B) and along T (t)."""
        key = (fil.p, x_k.tobytes(), T)
        flow = self._flows.get(k)
        if flow is None or flow[0] != key:
            if not T > 0:
                raise ArithmeticError(f"non-positive period T = {T:.4g}")
            flow = (key, RecordedFlow(fil, x_k, T * self.tau / self.steps, self.steps, self.order,
                                      tol=self.accuracy.inner_tol))
            self._flows[k] = flow
            self.maps += 1
        flow = flow[1]
        if blocks is None:
            return flow.q
        c_k, r_k, s_k = blocks
        eye, zero = np.eye(self.n), np.zeros((fil.p.N, 3))
        A = np.column_stack([difference_tangent(fil, r_k, flow.apply(perturb_tangent(fil, c_k, e))) for e in eye])
        B = np.column_stack([difference_tangent(fil, r_k, zero, perturb_tangent(fil, s_k, e)) for e in eye])
        return A, B, difference_tangent(fil, r_k, flow.apply(zero, self.tau / self.steps))

    def _spread(self, compute):
        before = self.maps
        out = shared(self.comm, self.K, compute, (ArithmeticError, StepFailure))
        if self.comm is not None and self.comm.Get_size() > 1:
            self.maps = before + self.comm.allreduce(self.maps - before)
        return out

    def invariance(self, fil, X):
        """(c, s, r): the nodes, their images' targets s_k and the residual rows r_k (K, n)."""
        c, T, rho = X[:-2].reshape(self.K, self.n), float(X[-2]), float(X[-1])
        W, _ = interpolation(self.K, 2 * np.pi * rho)
        s = W @ c
        x = [fil.perturb(self.q_ref, ck) for ck in c]
        ends = self._spread(lambda k: self._node(fil, k, x[k], T))
        r = np.array([fil.difference(ends[k], fil.perturb(self.q_ref, s[k])) for k in range(self.K)])
        return c, s, r

    def residual_at(self, fil, anchor, rows, X):
        c, _, r = self.invariance(fil, X)
        d = c - anchor
        return np.concatenate([r.ravel(), [np.sum(rows[0] * d), np.sum(rows[1] * d)]])

    def residual_function(self, base, phase_vector=None):
        """G(u, lam) with the phase conditions about the point `base` (their normals at base's parameter;
        `phase_vector` the angle's where base is an orbit's collapsed circle), guarded (a failed step, a
        state through the wall: a huge residual)."""
        anchor = base.c
        rows = self.phase_rows(self.filament(base.lam), anchor, phase_vector)

        def residual(u, lam):
            return guarded(lambda X: self.residual_at(self.filament(lam), anchor, rows, X), self.nu,
                           (ArithmeticError, StepFailure))(u)
        return residual

    def node_derivatives(self, fil, X):
        """(c, blocks): the nodes and each node's (A_k, B_k, t_k), the derivatives of its residual row r_k
        along c_k, along its target s_k and along T."""
        c, s, r = self.invariance(fil, X)
        return c, self._spread(lambda k: self._node(fil, k, fil.perturb(self.q_ref, c[k]), float(X[-2]),
                                                    (c[k], r[k], s[k])))

    def jacobian(self, fil, anchor, rows, X):
        """The exact Jacobian in X (nu x nu) of residual_at."""
        c, blocks = self.node_derivatives(fil, X)
        W, dW = interpolation(self.K, 2 * np.pi * float(X[-1]))
        ds_drho = 2 * np.pi * (dW @ c)
        K, n = self.K, self.n
        J = np.zeros((self.nu, self.nu))
        for k, (A, B, t_col) in enumerate(blocks):
            rows_k = slice(k * n, (k + 1) * n)
            J[rows_k, :K * n] = np.hstack([W[k, j] * B for j in range(K)])
            J[rows_k, k * n:(k + 1) * n] += A
            J[rows_k, -2] = t_col
            J[rows_k, -1] = B @ ds_drho[k]
        J[-2, :K * n] = rows[0].ravel()
        J[-1, :K * n] = rows[1].ravel()
        return J

    # -- what continuation/arclength.py asks ----------------------------------------------------
    def corrector_tolerances(self, n):
        return Tolerances(self.accuracy.target * float(np.sqrt(n)), 0.0, 1e-10)

    def corrector_jacobian(self, H, n, base, phase_vector, border, lam_scale):
        """The arclength corrector's Jacobian [[G_X, G_lam], [border]] assembled at each Newton point: G_X
        exact (jacobian), G_lam by central differences of the invariance rows (the phase rows, normal
        to the base's flow and angle, do not depend on lam)."""
        anchor = base.c
        rows = self.phase_rows(self.filament(base.lam), anchor, phase_vector)

        def assemble(Y):
            X, lam = Y[:-1], float(Y[-1]) * lam_scale
            # G_X first: it linearises the flows the residual at this point has just recorded
            G_X = self.jacobian(self.filament(lam), anchor, rows, X)
            h = 1e-4 * max(1.0, abs(lam))
            G_lam = (self.invariance(self.filament(lam + h), X)[2]
                     - self.invariance(self.filament(lam - h), X)[2]) / (2 * h)
            return np.vstack([np.column_stack([G_X, np.append(G_lam.ravel(), [0.0, 0.0]) * lam_scale]), border])

        self._context = AssembledJacobian(assemble)
        return self._context

    def preconditioner(self):
        """The inverse of the last assembled Jacobian (GMRES then takes one iteration)."""
        return lambda x: self._context.precondition(x)


class AssembledJacobian:
    """MatPython context of a Jacobian assembled (dense) by `assemble(X)` at each Newton point, and its
    inverse as the preconditioner. A flow that fails there, or a singular matrix, leaves NaN (the Krylov
    solve then stops with a reason) and its message in .failure."""

    def __init__(self, assemble):
        self.assemble, self.failure = assemble, None

    def set_base(self, X):
        self.failure = None
        try:
            self.matrix = self.assemble(np.array(X))
            self.inverse = np.linalg.inv(self.matrix)
        except (ArithmeticError, StepFailure, np.linalg.LinAlgError) as err:
            self.failure = str(err)
            self.matrix = self.inverse = np.full((len(X), len(X)), np.nan)

    def mult(self, mat, x, y):
        y.array = self.matrix @ x.array_r

    def precondition(self, x):
        return self.inverse @ x
