"""The derivative of the discrete BDF2 flow: tangent-linear steps along a recorded trajectory.

A step solves R(z; x_n) = 0 for z = (lambda, u_{n+1}), x_n = (q_n, u_n, Y_n, Y_{n-1}, dt). Its derivative
in a direction dx_n is the solution dz of R_z dz = -R_x dx_n: one linear system per step, solved in the
compiled core by GMRES preconditioned with the step's approximate Jacobian factored at its solution.
The products R_z v and R_x dx are central differences of the step residual alone (one step, in a and
rad: nothing is amplified by the flow), so a perturbation of the start is propagated linearly however
much the flow magnifies it, which differences of the whole map cannot do once a multiplier is large.
Measured: 6e-11 relative to fourth-order differences of a 50-step flow; a product costs about three
time-T maps (N = 20), and a recorded flow serves every direction.

Tangents of orientations are lab-frame rotation vectors (q -> qexp(eps w) (x) q), one row per segment."""
from dataclasses import dataclass

import numpy as np

from .. import _core
from ..model.quaternion import dexp, dexpinv, qexp, rotmat
from .bdf2 import BDF2Integrator, StepFailure



def position_tangent(p, q, dw):
    """d Y (N, 3) of the robot-arm centres for lab rotations dw (N, 3) of the segments (dw_0 = 0)."""
    t = rotmat(q)[:, :, 0]
    dt = np.cross(dw, t)
    dY = np.zeros_like(dt)
    dY[1:] = np.cumsum(0.5 * p.dL * (dt[:-1] + dt[1:]), axis=0)
    return dY


def perturb_tangent(fil, w, v, dq=None):
    """Lab rotations (N, 3) of q (+) (w + eps v) per unit eps, q itself turned by lab rotations dq (N, 3)
    where given: dexp_w(v) + R(w) dq; the base row zero."""
    W = fil.rotation_vectors(w)
    out = np.zeros((fil.p.N, 3))
    out[1:] = dexp(W, fil.rotation_vectors(v))
    if dq is not None:
        out[1:] += np.einsum("nij,nj->ni", rotmat(qexp(W)), dq[1:])
    return out


def difference_tangent(fil, r, dy, dx=None):
    """d (y (-) x) (ndof,) for lab rotations dy of y and dx of x (N, 3), r = y (-) x: since
    qexp(r + dr) = qexp(dy) qexp(r) qexp(-dx) to first order, dr = dexpinv_r(dy - R(r) dx)."""
    R = fil.rotation_vectors(r)
    d = dy[1:].copy()
    if dx is not None:
        d -= np.einsum("nij,nj->ni", rotmat(qexp(R)), dx[1:])
    d = dexpinv(R, d)
    return d[:, 1].copy() if fil.p.planar else d.ravel()


@dataclass(frozen=True)
class StepDirection:
    """A direction of a step's inputs, read by name by the compiled core (step_tangent)."""
    dw: np.ndarray         # (N, 3) lab rotations of q^n
    du: np.ndarray         # (ndof,) of u^n
    dY: np.ndarray         # (N, 3) of Y^n
    dYprev: np.ndarray     # (N, 3) of Y^{n-1}
    ddt: float


class TangentFailure(StepFailure):
    """A tangent step whose linear solve did not converge (a step failure: spread to every rank of a
    multiple-shooting solve alike)."""


class _RecordingIntegrator(BDF2Integrator):
    """BDF2Integrator that keeps each step's problem and solution."""

    def start(self, q0, t0=0.0):
        super().start(q0, t0)
        self.records = []

    def _solve(self, problem, z, q_out, Y_out):
        out = super()._solve(problem, z, q_out, Y_out)
        if out[0] == 0:
            self.records.append((problem, z.copy()))
        return out


class RecordedFlow:
    """The fixed-step BDF2 flow from q0 with nsteps steps of dt, every step's problem and solution kept
    (and its approximate Jacobian at the solution, factored on first use): .q is the end state, .apply(dw0, ddt) the derivative of the end state (lab
    rotations, (N, 3)) along lab rotations dw0 of the start and a change ddt of the step."""

    def __init__(self, filament, q0, dt, nsteps, tol=1e-10, maxit=50, rtol=1e-10, max_products=100):
        self.fil = filament
        self.rtol, self.max_products = float(rtol), int(max_products)
        integ = _RecordingIntegrator(filament, dt, tol=tol, maxit=maxit)
        integ.start(q0)
        self.q0 = integ.q
        for _ in range(nsteps):
            integ.step()
        self.q = integ.q
        self.records = integ.records
        self.factors = None           # each step's approximate Jacobian at its solution, on first use
        self.products = 0             # residual-derivative products of the tangent steps so far

    def _factor_steps(self):
        """The preconditioners: the step's approximate Jacobian factored at its solution, not the
        integration's (reused from earlier steps): 3.0 products per tangent step instead of 6.9 (N = 20,
        whirling), for one factorisation per step shared by every direction."""
        n = len(self.records[0][1]) if self.records else 0
        self.factors = []
        for problem, z in self.records:
            J, piv = np.empty((n, n)), np.empty(n, dtype=np.intc)
            if _core.step_factor(self.fil.core_params, problem, z, J, piv) != 0:
                raise TangentFailure("a step's approximate Jacobian is singular at its solution")
            self.factors.append((J, piv))

    def apply(self, dw0, ddt=0.0):
        fil, p = self.fil, self.fil.p
        dw = np.array(dw0, dtype=float).reshape(p.N, 3)
        dw[0] = 0.0
        du = np.zeros(fil.ndof)
        dY = position_tangent(p, self.q0, dw)
        dYprev = dY.copy()
        nl = fil.nlam
        if self.factors is None:
            self._factor_steps()
        for n, ((problem, z), (J, piv)) in enumerate(zip(self.records, self.factors)):
            direction = StepDirection(dw=dw, du=du, dY=dY, dYprev=dYprev, ddt=float(ddt))
            dz, dw_new, dY_new = np.empty(len(z)), np.empty((p.N, 3)), np.empty((p.N, 3))
            status, its, relres = _core.step_tangent(fil.core_params, problem, direction, z, J, piv,
                                                     self.rtol, self.max_products, dz, dw_new, dY_new)
            self.products += its
            if status != 0:
                raise TangentFailure(f"tangent of step {n + 1}: GMRES reached a relative residual of "
                                     f"{relres:.2e} > {self.rtol:g} in {its} products")
            dw, du, dYprev, dY = dw_new, dz[nl:], dY, dY_new
        return dw
